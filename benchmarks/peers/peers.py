"""jaxfsi against the codes a user would pick instead: PySPH 1.0b2
(serial and OpenMP) and jax-sph 0.1.0, each in its own environment (``setup.sh``), on the
same dam break at the same resolution, measured in one run: the column of Martin & Moyce's
n^2 = 2 case (PySPH's own example: 1 m wide, 2 m high, g = 9.81 m/s^2, c = 10 sqrt(2 g H),
in a 4 m x 4 m tank) at dx = a / 25 (0.04 m) by default, to t = 1 s. Each code's surge
front (the fluid's largest x within 3 dx of the floor) against Martin & Moyce's
measurement (:func:`jaxfsi.scenes.dam_break.front_against_martin_moyce`, the mean relative
error over their points before the far wall), its run time and fluid particle-steps per
second, and its pair interactions per second (particle-steps times the neighbours within
the kernel's support a particle of the initial lattice has: the same for codes with the
same kernel and support). jaxfsi runs on PySPH's numerics (Wendland C2 at h = 1.3 dx,
alpha = 0.1, float64), then in float32 and with the paper's Gaussian (``--jaxfsi``);
jax-sph with its Wendland C2 at h = 1.3 dx, in float64, at the spacings ``--jax-sph-dx``
(it takes about ten times as long). Writes ``benchmarks/results/peers.{json,md,png}``
(error against run time, one point a code and resolution). A peer whose environment is
missing is skipped with a message; one that fails is a row saying why.

    bash benchmarks/peers/setup.sh              # once: the peers' environments
    python benchmarks/peers/peers.py            # dx 0.04
    # 5k, 20k and 1.3k particles, each code twice (PySPH blows up at 20k by t = 0.41 s)
    python benchmarks/peers/peers.py --dx 0.02,0.01,0.04 --t-end 0.8,0.35,0.8 --extra-dx 0.04,0.02 --repeats 2
"""

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # benchmarks/_results
import _results  # noqa: E402

G, H, A, TANK = 9.81, 2.0, 1.0, 4.0
C0 = 10.0 * math.sqrt(2 * G * H)


def peers_root():
    return Path(os.environ.get("JAXFSI_PEERS", Path.home() / ".cache" / "jaxfsi-peers"))


#: jaxfsi's kernels in the comparison: (name, h / dx); PySPH's dam break runs Wendland C2
#: (its WendlandQuintic in 2D) at h = 1.3 dx, with Monaghan's alpha = 0.1
KERNELS = {"wendland": ("wendland", 1.3), "gaussian": ("gaussian", None)}
ALPHA = 0.1


#: jaxfsi's time-step rules: its own bound (``jaxfsi.sph.timestep.stable_dt``), or PySPH's
#: CFL number 0.3 on the acoustic bound, 0.3 h / (c0 + v_ref), held fixed (PySPH adapts it
#: to the flow: 0.3 h / (c0 + max h v_ij.x_ij / r^2), and the force and viscous bounds)
STEP_RULES = ("own", "pysph")
V_REF = 2.0 * math.sqrt(G * H)  # the fastest flow jaxfsi's dam break expects [m/s]


def jaxfsi_code(rule):
    """The name of jaxfsi's row at the step ``rule``."""
    return "jaxfsi" + (", PySPH's dt" if rule == "pysph" else "")


def jaxfsi_run(dx, tf, precision, kernel, rule="own"):
    """jaxfsi's dam break on the same column, in a process of its own (its precision fixed
    when JAX starts), with PySPH's artificial viscosity, ``kernel`` (:data:`KERNELS`) and
    the step of ``rule`` (:data:`STEP_RULES`)."""
    name, h_factor = KERNELS[kernel]
    code = f"""
import json, jax
jax.config.update("jax_enable_x64", {precision == "float64"})
import numpy as np, jaxfsi
def make(**step):
    return jaxfsi.scenes.dam_break(H={H}, L={A}, tank_length={TANK}, tank_height={TANK}, dx={dx}, c0={C0},
                                   t_end={tf}, alpha={ALPHA}, kernel="{name}", h_factor={h_factor}, **step)
scene = make()
S = scene.fluid.structure
if "{rule}" == "pysph":
    scene = make(dt=0.3 * S.h / ({C0} + {V_REF}), force_dt=True)
r = jaxfsi.simulate(scene, progress=False)
print(json.dumps({{"code": "{jaxfsi_code(rule)}",
                  "threads": {os.cpu_count()}, "precision": "{precision}",
                  "kernel": type(S.kernel).__name__, "h_over_dx": S.h / S.dx,
                  "support_over_dx": S.kernel.support * S.h / S.dx, "dt_s": scene.dt,
                  "n_fluid": r.summary["n_fluid"], "n_steps": r.summary["n_steps"],
                  "run_s": r.summary["run_s"], "compile_s": r.summary["compile_s"],
                  "t": np.asarray(r.records["t"]).tolist(),
                  "front": np.asarray(r.records["front"]).tolist()}}))
"""
    return [sys.executable, "-c", code], {}


def pysph_run(dx, tf, out, threads):
    python = peers_root() / "pysph" / "bin" / "python"
    if not python.exists():
        return None, (f"PySPH skipped: no environment at {python.parent.parent} "
                      "(bash benchmarks/peers/setup.sh pysph)")
    command = [str(python), str(HERE / "pysph_dam_break.py"), "--dx", str(dx), "--tf", str(tf), "--out", out]
    if threads > 1:
        command.append("--openmp")
    return command, {"OMP_NUM_THREADS": str(threads)}


def jax_sph_run(dx, tf, out):
    env = peers_root() / "jax-sph"
    python = env / "bin" / "python"
    if not python.exists() or not (env / "src" / "cases" / "db.py").exists():
        return None, f"jax-sph skipped: no environment with its v0.1.0 source at {env} " \
                     "(bash benchmarks/peers/setup.sh jax-sph)"
    return [str(python), str(HERE / "jaxsph_dam_break.py"), "--src", str(env / "src"), "--dx", str(dx),
            "--tf", str(tf), "--out", out, "--dtype", "float64", "--kernel", "WC2K"], {}


def measure(command, extra_env, timeout):
    """The JSON line a run prints, or a row saying why there is none."""
    rows, why = _results.json_lines(command, timeout, extra_env)
    if why is not None or not rows:
        return {"outcome": "failed", "cause": (why or "no output")[:300]}
    return {"outcome": "ran", **rows[-1]}


def fastest(kept, row):
    """Of two runs of one code (``kept`` None: the first), the faster that ran, with the run
    times of all its runs that ran."""
    if kept is None:
        return {**row, "run_s_all": [row["run_s"]] if row["outcome"] == "ran" else []}
    if row["outcome"] != "ran":
        return kept
    times = kept["run_s_all"] + [row["run_s"]]
    return {**(row if kept["outcome"] != "ran" or row["run_s"] < kept["run_s"] else kept), "run_s_all": times}


def lattice_neighbours(support_over_dx):
    """The neighbours within ``support_over_dx`` spacings a particle inside a square lattice
    has (itself left out)."""
    import numpy as np

    k = int(support_over_dx) + 1
    i, j = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1))
    return int(np.count_nonzero(i**2 + j**2 < support_over_dx**2)) - 1


def score(row, dx):
    """Front error against Martin & Moyce, fluid particle-steps and pair interactions per
    second."""
    import numpy as np

    from jaxfsi.scenes.dam_break import front_against_martin_moyce
    from jaxfsi.summary import available

    t, front = np.asarray(row.pop("t")), np.asarray(row.pop("front"))
    row.update(available(front_against_martin_moyce(t, front, A, G, TANK))[0])
    row["particle_steps_per_s"] = row["n_fluid"] * row["n_steps"] / row["run_s"]
    row["neighbours"] = lattice_neighbours(row["support_over_dx"])
    row["pair_interactions_per_s"] = row["particle_steps_per_s"] * row["neighbours"]
    row["dx"] = dx
    row["front_series"] = {"t_s": t.tolist(), "x_m": front.tolist()}
    return row


def markdown(result):
    lines = ["# jaxfsi against PySPH and jax-sph on the same dam break", "",
             f"{result['date']}, {result['machine']}"
             + ("" if result.get("complete", True) else " (INCOMPLETE: the run stopped before its last row)")
             + f"; the Martin & Moyce n^2 = 2 column (a = {A} m, "
             f"H = {H} m, tank {TANK} m x {TANK} m, c = {C0:.3g} m/s) to t_end; front "
             "error: mean relative error against Martin & Moyce (1952) before the far wall.", "",
             "threads: what the code may use (PySPH's OpenMP threads; jaxfsi and jax-sph: the CPUs, "
             "XLA's runtime choosing its own). neighbours: within the kernel's support of a particle "
             "inside the initial lattice; pair interactions/s = particle-steps/s x neighbours. "
             "x OpenMP: this row's particle-steps/s and time to t_end against PySPH OpenMP's at the "
             "same dx (above 1: faster). Steps: each code's own time-step rule, but jaxfsi's PySPH's dt "
             "rows: 0.3 h / (c0 + v_ref), PySPH's CFL number on jaxfsi's fixed bound (v_ref = 2 sqrt(g H)); "
             "PySPH adapts its dt to the flow. "
             + (f"Run: the fastest of {result['repeats']} runs, one code after another (all in "
                "peers.json's run_s_all); jax-sph once." if result.get("repeats", 1) > 1 else ""), "",
             "| code | kernel, h/dx | neighbours | precision | threads | dx [m] | t_end [s] | fluid "
             "particles | steps | run [s] | particle-steps/s | pair interactions/s | x OpenMP (steps/s, "
             "time) | front error |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    openmp = {r["dx"]: r for r in result["rows"] if r["outcome"] == "ran" and r["code"].endswith("OpenMP")}
    for r in result["rows"]:
        if r["outcome"] != "ran":
            lines.append(f"| {r['code']} | | | | | {r['dx']} | {r.get('t_end', '')} | | | | | | | "
                         f"{r['outcome']}: {r['cause'][:120]} |")
            continue
        err = "" if r["front_martin_moyce_rel_error"] is None else f"{r['front_martin_moyce_rel_error']:.3g}"
        kernel = f"{r.get('kernel', '?')} {r.get('h_over_dx', float('nan')):.2g}"
        ref = openmp.get(r["dx"])
        vs = "" if ref is None else (f"{r['particle_steps_per_s'] / ref['particle_steps_per_s']:.2f}, "
                                     f"{ref['run_s'] / r['run_s']:.2f}")
        lines.append(f"| {r['code']} | {kernel} | {r['neighbours']} | {r['precision']} | {r['threads']} | "
                     f"{r['dx']} | {r.get('t_end', '')} | {r['n_fluid']} | {r['n_steps']} | "
                     f"{r['run_s']:.1f} | "
                     f"{r['particle_steps_per_s']:.3g} | {r['pair_interactions_per_s']:.3g} | {vs} | {err} |")
    for message in result["skipped"]:
        lines += ["", f"- {message}"]
    return lines


def plot(result, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    by_code = {}
    for r in result["rows"]:
        if r["outcome"] == "ran" and r["front_martin_moyce_rel_error"] is not None:
            by_code.setdefault(f"{r['code']} ({r.get('kernel', '?')}, {r['precision']})", []).append(r)
    for label, rows in by_code.items():
        rows.sort(key=lambda r: r["run_s"])
        ax.loglog([r["run_s"] for r in rows], [r["front_martin_moyce_rel_error"] for r in rows], "o-",
                  label=label)
        for r in rows:
            ax.annotate(f"dx {r['dx']}", (r["run_s"], r["front_martin_moyce_rel_error"]), fontsize=7)
    ax.set_xlabel("run time [s] (compilation excluded)")
    ax.set_ylabel("front error against Martin & Moyce")
    ax.set_title("dam break, n^2 = 2 column, same machine, one run", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _numbers(text):
    """The numbers of a comma-separated list (none for an empty one)."""
    return [float(v) for v in text.split(",") if v.strip()]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dx", default="0.04", help="comma-separated spacings [m] (default 0.04)")
    parser.add_argument("--t-end", default="1.0",
                        help="end time [s] (default 1), or one a spacing of --dx (comma-separated)")
    parser.add_argument("--threads", type=int, default=os.cpu_count(), help="PySPH OpenMP threads")
    parser.add_argument("--jaxfsi", default="float64:wendland,float64:wendland:pysph,float32:wendland,"
                        "float64:gaussian",
                        help="jaxfsi's rows, comma-separated precision:kernel[:step rule] (kernel: "
                             f"{', '.join(KERNELS)}; wendland: PySPH's Wendland C2 at h = 1.3 dx; step rule: "
                             f"{', '.join(STEP_RULES)}, default own)")
    parser.add_argument("--extra-dx", default=None,
                        help="the spacings of --dx jaxfsi's extra rows (float32, the Gaussian) run at "
                             "(comma-separated; default: all); its float64 Wendland rows run at every --dx")
    parser.add_argument("--repeats", type=int, default=1,
                        help="runs of each code but jax-sph at each dx, one code after another; a row keeps "
                             "the fastest (all run times listed)")
    parser.add_argument("--jax-sph-dx", default="0.04",
                        help="the spacings of --dx jax-sph runs at (comma-separated; none: '')")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds a run may take")
    parser.add_argument("--out", type=Path, default=_results.RESULTS, help="results folder")
    args = parser.parse_args(argv)
    try:
        spacings = [float(v) for v in args.dx.split(",")]
        ends = _numbers(args.t_end)
        slow = _numbers(args.jax_sph_dx)
        extras = spacings if args.extra_dx is None else _numbers(args.extra_dx)
    except ValueError:
        parser.error(f"--dx, --t-end, --extra-dx and --jax-sph-dx must be comma-separated numbers, got "
                     f"{args.dx!r}, {args.t_end!r}, {args.extra_dx!r}, {args.jax_sph_dx!r}")
    if not all(0 < s <= 0.2 for s in spacings):
        parser.error(f"--dx must lie in (0, 0.2] m, got {args.dx}")
    if len(ends) not in (1, len(spacings)) or not all(t > 0 for t in ends):
        parser.error(f"--t-end must be one positive time or one a spacing, got {args.t_end}")
    t_end = dict(zip(spacings, ends * len(spacings) if len(ends) == 1 else ends))
    if args.threads < 1 or args.repeats < 1:
        parser.error(f"--threads and --repeats must be at least 1, got {args.threads}, {args.repeats}")
    ours = [tuple(v.split(":")) + ("own",) * (v.count(":") == 1) for v in args.jaxfsi.split(",")]
    if not all(len(v) == 3 and v[0] in ("float32", "float64") and v[1] in KERNELS and v[2] in STEP_RULES
               for v in ours):
        parser.error(f"--jaxfsi must be comma-separated precision:kernel[:step rule], got {args.jaxfsi!r}")
    best, skipped = {}, []  # (dx, run) -> the fastest of its runs

    def save(complete):
        result = {"benchmark": "peers", **_results.provenance(),
                  "t_end": {str(k): v for k, v in t_end.items()}, "repeats": args.repeats,
                  "rows": list(best.values()),
                  "skipped": skipped, "complete": complete}
        _results.save("peers", result, markdown(result), directory=args.out)
        return result

    with tempfile.TemporaryDirectory() as scratch:
        for dx in spacings:
            runs = [(jaxfsi_code(row[2]), *jaxfsi_run(dx, t_end[dx], *row)) for row in ours
                    if row[:2] == ("float64", "wendland") or dx in extras]
            runs.append(("PySPH 1.0b2 serial", *pysph_run(dx, t_end[dx], f"{scratch}/pysph1-{dx}", 1)))
            if args.threads > 1:
                runs.append(("PySPH 1.0b2 OpenMP", *pysph_run(dx, t_end[dx], f"{scratch}/pysphN-{dx}",
                                                              args.threads)))
            if dx in slow:
                runs.append(("jax-sph 0.1.0", *jax_sph_run(dx, t_end[dx], f"{scratch}/jaxsph-{dx}")))
            for _, command, extra in runs:
                if command is None and extra not in skipped:
                    print(extra, file=sys.stderr)
                    skipped.append(extra)
            runs = [run for run in runs if run[1] is not None]
            for repeat in range(args.repeats):
                for k, (code, command, extra) in enumerate(runs):
                    if repeat and code.startswith("jax-sph"):
                        continue
                    print(f"{code}, dx {dx} (run {repeat + 1} of {args.repeats}) ...", file=sys.stderr,
                          flush=True)
                    row = measure(command, extra, args.timeout)
                    row = score(row, dx) if row["outcome"] == "ran" else {"code": code, "dx": dx, **row}
                    row["t_end"] = t_end[dx]
                    best[dx, k] = fastest(best.get((dx, k)), row)
                    save(complete=False)  # after every run: a long run that is stopped keeps what it measured
    result = save(complete=True)
    plot(result, args.out / "peers.png")
    print("\n".join(markdown(result)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
