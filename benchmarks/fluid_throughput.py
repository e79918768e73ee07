"""Fluid throughput: particle-steps per second of the dam break (paper 5.2, rigid walls).

Three tables, side by side in one invocation (each precision in its own process: x64 is
global to a process):

- **from rest**: the first steps of the collapse (the column still compact, few
  neighbour rebuilds) at H/25 and H/50 in float32 and float64, and H/50 with the
  neighbour list rebuilt every step (skin 0) against the default Verlet list;
- **whole runs**: the scene run to its end (t sqrt(g/H) = 7.5: the impact, the run-up and
  the splash, every rebuild counted) as a user runs it (:func:`jaxfsi.simulate`, its
  records, frames and checks included), at H/50 (the faster of two runs) and H/100 in
  float32 and H/50 in float64;
- **padding**: what the pair passes evaluate against what they need, at the start and
  the end of each whole run: neighbour slots evaluated a step (the fluid rows' once, the
  wet wall rows' twice: the wall pressure and the fluid-wall pairs) per pair within the
  kernel's support.

Writes ``benchmarks/results/fluid_throughput.{json,md}``.

    python benchmarks/fluid_throughput.py           # full: 2000 steps from rest, whole runs to H/100
    python benchmarks/fluid_throughput.py --quick   # about a minute: 300 steps from rest at H/25, H/50;
                                                    # the whole run at H/25 only
"""

import argparse
import json
import os
import subprocess
import sys

import _results

import jaxfsi


def from_rest(per_h, skin, n_steps, repeats):
    """The first ``n_steps`` from rest, best of ``repeats`` (compilation left out)."""
    import time

    import jax

    from jaxfsi import driver

    scene = jaxfsi.scenes.dam_break(dx=0.6 / per_h, skin=skin)
    chunk = n_steps // 5
    run, compile_s, state0, _ = driver.compiled(scene, scene.params, chunk)
    best = None
    for _ in range(repeats):
        state = state0
        jax.block_until_ready(state)
        t0 = time.perf_counter()
        for _ in range(5):
            state, _ = run(state)
        jax.block_until_ready(state)
        elapsed = time.perf_counter() - t0
        best = elapsed if best is None else min(best, elapsed)
    driver.check(scene, state)
    return {"case": f"dam-break H/{per_h}" + (", rebuild every step" if skin == 0 else ""),
            "n_particles": scene.n_fluid, "n_wall": scene.fluid.structure.n_wall, "n_steps": 5 * chunk,
            "run_s": best, "compile_s": compile_s, "step_ms": 1e3 * best / (5 * chunk),
            "particle_steps_per_s": scene.n_fluid * 5 * chunk / best,
            "neighbor_builds": int(state.fluid.neighbors.n_builds),
            "max_neighbors": scene.fluid.structure.spec.max_neighbors}


def padding(scene, fluid_state):
    """Neighbour slots evaluated a step and the pairs within the support at ``fluid_state``:
    ``(slots, pairs)``, fluid-fluid pairs once each (the list's half rows) and fluid-wall
    pairs once (their wall rows); the slots of the fluid rows once and of the wet wall rows
    the passes evaluate (``wet_capacity``) twice."""
    import numpy as np

    S = scene.fluid.structure
    nf, nw = S.n_fluid, S.n_wall
    idx = np.asarray(fluid_state.neighbors.idx)
    x = np.concatenate([np.asarray(fluid_state.x), np.asarray(scene.fluid.wall.x)])
    active = np.concatenate([np.asarray(fluid_state.active), np.ones(nw, bool)])
    n = nf + nw
    listed = idx < n
    j = np.where(listed, idx, 0)
    r = np.linalg.norm(x[:, None, :] - x[j], axis=2)
    near = listed & (r < S.kernel.support * S.h) & active[:, None] & active[j]
    k = idx.shape[1]
    return nf * k + 2 * S.spec.wet_capacity * k, int(near.sum())


def whole_run(per_h, repeats=1):
    """The scene to its end through :func:`jaxfsi.simulate`, the fastest of ``repeats``
    runs, and its padding at t = 0 and at the end."""
    scene = jaxfsi.scenes.dam_break(dx=0.6 / per_h)
    start = jaxfsi.initial_state(scene, scene.params)
    runs = [jaxfsi.simulate(scene, progress=False) for _ in range(repeats)]
    result = min(runs, key=lambda r: r.summary["run_s"])
    s = result.summary
    slots0, pairs0 = padding(scene, start.fluid)
    slots1, pairs1 = padding(scene, result.final.fluid)
    return {"case": f"dam-break H/{per_h}, whole run", "n_particles": scene.n_fluid, "repeats": repeats,
            "run_s_all": [r.summary["run_s"] for r in runs],
            "n_wall": scene.fluid.structure.n_wall, "n_steps": s["n_steps"], "t_end_s": scene.t_end,
            "run_s": s["run_s"], "compile_s": s["compile_s"], "step_ms": 1e3 * s["run_s"] / s["n_steps"],
            "particle_steps_per_s": s["particle_steps_per_s"], "neighbor_builds": s["neighbor_builds"],
            "max_neighbors": scene.fluid.structure.spec.max_neighbors,
            "capacity_raised": s.get("capacity_raised", []),
            "padding": {"start": {"slots": slots0, "pairs": pairs0},
                        "end": {"slots": slots1, "pairs": pairs1}}}


def measure(precision, plan):
    """Run in a child process: the rows of ``plan`` [(kind, arguments)] in this precision."""
    import jax

    if precision == "float64":
        jax.config.update("jax_enable_x64", True)
    rows = []
    for kind, arguments in plan:
        row = from_rest(*arguments) if kind == "from rest" else whole_run(*arguments)
        rows.append({"table": kind, "precision": precision, **row})
    return rows


def _plans(quick):
    if quick:
        rest = [("from rest", (25, None, 300, 1)), ("from rest", (50, None, 300, 1))]
        return {"float32": rest + [("whole run", (25,))], "float64": rest}
    rest = [("from rest", (25, None, 2000, 3)), ("from rest", (50, None, 2000, 3)),
            ("from rest", (50, 0.0, 2000, 3))]
    return {"float32": rest + [("whole run", (50, 2)), ("whole run", (100,))],
            "float64": rest + [("whole run", (50,))]}


def _tables(result):
    rows = result["rows"]
    f32 = {r["case"]: r["particle_steps_per_s"] for r in rows if r["precision"] == "float32"}
    lines = [
        "# Fluid throughput: dam break (rigid walls), particle-steps per second",
        "",
        f"{result['date']}, {result['machine']}, jax {result['jax_version']}"
        + (" (--quick)" if result["quick"] else ""),
        "",
        "| case | fluid particles | wall particles | precision | steps | step [ms] | "
        "particle-steps/s | vs float32 | neighbour builds | neighbour slots a row | compile [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ratio = r["particle_steps_per_s"] / f32[r["case"]] if r["case"] in f32 else float("nan")
        lines.append(
            f"| {r['case']} | {r['n_particles']} | {r['n_wall']} | {r['precision']} | "
            f"{r['n_steps']} | {r['step_ms']:.2f} | {r['particle_steps_per_s']:.3g} | {ratio:.2f} | "
            f"{r['neighbor_builds']} | {r['max_neighbors']} | {r['compile_s']:.1f} |")
    for precision in ("float32", "float64"):
        by = {r["case"]: r["particle_steps_per_s"] for r in rows if r["precision"] == precision}
        every = by.get("dam-break H/50, rebuild every step")
        if every:
            lines += ["", f"Verlet list (skin = support/4) against a rebuild every step, H/50 "
                      f"{precision}: {by['dam-break H/50'] / every:.2f}x the throughput."]
    whole = [r for r in rows if r["table"] == "whole run"]
    lines += ["", "Padding of the whole runs: neighbour slots the pair passes evaluate a step (fluid rows "
              "once, the wall rows with fluid near them twice, as many as the wet-row capacity) per pair "
              "within the kernel's support.", "",
              "| case | precision | slots a step | pairs at t = 0 | slots per pair | pairs at the end | "
              "slots per pair | capacity raised |", "|---|---|---|---|---|---|---|---|"]
    for r in whole:
        p0, p1 = r["padding"]["start"], r["padding"]["end"]
        raised = ", ".join(f"{c['capacity']} {c['from']} -> {c['to']}" for c in r["capacity_raised"]) or "no"
        lines.append(f"| {r['case']} | {r['precision']} | {p0['slots']} | {p0['pairs']} | "
                     f"{p0['slots'] / p0['pairs']:.2f} | {p1['pairs']} | {p1['slots'] / p1['pairs']:.2f} | "
                     f"{raised} |")
    repeated = "; ".join(f"{r['case']} {r['precision']}: the faster of {r['repeats']} runs ("
                         + ", ".join(f"{t:.1f} s" for t in r["run_s_all"]) + ")"
                         for r in whole if r.get("repeats", 1) > 1)
    lines += ["", "Particle-steps count fluid particles only. From rest: the first steps of the collapse, "
              "compilation left out, best of the repeats. Whole runs: `jaxfsi.simulate` to t_end (records, "
              "frames and checks included; compilation apart), one run each"
              + (f" but {repeated}." if repeated else ".")]
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a subset, about a minute")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    plans = _plans(args.quick)
    if args.child:
        print(json.dumps(measure(args.child, plans[args.child])))
        return
    rows = []
    for precision in ("float32", "float64"):
        cmd = [sys.executable, __file__, "--child", precision] + (["--quick"] if args.quick else [])
        out = subprocess.run(cmd, capture_output=True, text=True, env=os.environ)
        if out.returncode:
            sys.exit(f"the {precision} measurement failed:\n{out.stderr[-3000:]}")
        rows += json.loads(out.stdout.strip().splitlines()[-1])
    result = {"benchmark": "fluid_throughput", **_results.provenance(), "quick": args.quick,
              "precision": "float32 and float64 (per row)", "rows": rows}
    _results.save("fluid_throughput", result, _tables(result), show=True)


if __name__ == "__main__":
    main()
