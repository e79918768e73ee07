"""Error against run time: every validation scene at a ladder of
resolutions, in float32 and float64, each rung's error against its reference beside its
compile and run time. Writes ``benchmarks/results/error_vs_runtime.{json,csv,md,png}``
(rows ``scene``, ``quantity``, ``precision``, ``resolution``, ``n_fluid``, ``n_dof``,
``n_steps``, ``compile_s``, ``run_s``, ``error``, ``reference``, ``outcome``).

Each (scene, precision) ladder runs in its own process (the precision is fixed when JAX
starts), one rung after another, through ``jaxfsi.simulate``; a rung a scene refuses (a
first-order cover in float32) or a run that stops is a row with that outcome and its
reason. Before anything runs, every rung's memory is estimated from the coarsest rung's
particle and DOF counts (scaled by the resolution squared) and a ladder that would not fit
half this machine's memory is refused with the estimate.

    python benchmarks/error_vs_runtime.py                 # the full ladders (tens of minutes)
    python benchmarks/error_vs_runtime.py --quick         # a subset under 2 minutes (CI runs it)
    python benchmarks/error_vs_runtime.py --scenes cantilever --ladder cantilever=0.05,0.025
    python benchmarks/error_vs_runtime.py --quick --out /tmp/evr   # results elsewhere
    python benchmarks/error_vs_runtime.py --render        # the md/csv/png again from the json
    python benchmarks/error_vs_runtime.py --scenes elastic-gate --merge   # one scene's rows again
"""

import argparse
import csv
import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import _results

import jaxfsi


@dataclass(frozen=True)
class Ladder:
    """One scene's study: the scene keyword that sets its resolution, the rungs (coarse to
    fine), the rungs of ``--quick`` (none: left out) and its precisions, the quantities
    (label and the metric keys of its value, its relative error and its reference value,
    or None), fixed scene options, and what the reference is."""

    key: str
    rungs: tuple
    quick: tuple
    quantities: tuple
    reference: str
    options: dict = field(default_factory=dict)
    precisions: tuple = ("float32", "float64")
    quick_precisions: tuple = ("float32", "float64")
    self_reference: bool = False  # no external reference: the error is against the finest rung


LADDERS = {
    "hydrostatic-tank": Ladder(  # 0.4 m of water in the 0.5 m tank: every rung's spacing divides both
        "dx", (0.05, 1 / 30, 0.025, 0.02), (0.05, 1 / 30),
        (("bottom load", "bottom_point_load_n", "bottom_point_load_rel_error", "bottom_point_load_ref_n"),),
        "rho g d dx per particle spacing on the bottom (hydrostatics), NMM walls",
        quick_precisions=("float32",), options={"depth": 0.4}),
    "dam-break": Ladder(
        "dx", (0.05, 0.024, 0.012), (),  # H/12, H/25, H/50: spacings that divide the 0.6 m x 1.2 m column
        (("P1 rise t*", "p1_rise_tstar", "p1_rise_tstar_rel_error", "p1_rise_tstar_ref"),
         ("P1 plateau t* 3-5", "p1_mean_3_5_pstar", "p1_mean_3_5_pstar_rel_error", "p1_mean_3_5_pstar_ref"),
         ("front vs Martin & Moyce", None, "front_martin_moyce_rel_error", None)),
        "Buchner (2002) P1 at 0.2 H; Martin & Moyce (1952) front (their column is 2x as high "
        "as wide, the paper's half as high: an aspect-ratio caveat)"),
    "cantilever": Ladder(
        "mesh_size", (0.05, 0.025, 0.0125, 0.00625), (0.05, 0.025, 0.0125),
        (("tip deflection", "tip_deflection_m", "tip_deflection_rel_error", "tip_deflection_ref_m"),),
        "Timoshenko beam, static tip shear (linear covers)", quick_precisions=("float64",)),
    "oscillating-plate": Ladder(
        "mesh_size", (0.01, 0.005, 0.0025), (0.01, 0.005),
        (("period", "period_s", "period_rel_error", "period_ref_s"),),
        "Gray et al. (2001) plate, first-mode period (linear covers)", quick_precisions=("float64",)),
    "hydrostatic-plate": Ladder(
        "dx", (0.1, 0.05, 0.025), (),
        (("deflection vs thin plate", "midspan_deflection_m", "midspan_deflection_rel_error",
          "midspan_deflection_ref_m"),
         ("deflection vs NMM plate alone", "midspan_deflection_m", "midspan_vs_solid_alone_rel_error",
          "midspan_deflection_solid_alone_m")),
        "thin-plate theory q L^4 / (384 D); the same NMM plate under rho g H (static)"),
    "elastic-gate": Ladder(
        "dx", (0.005, 0.004, 0.0025), (),  # spacings that divide the tank's 0.1 m x 0.14 m
        (("peak tip ux", "gate_tip_ux_max_m", "gate_tip_ux_max_rel_error", "gate_tip_ux_max_ref_m"),
         ("peak tip uy", "gate_tip_uy_max_m", "gate_tip_uy_max_rel_error", "gate_tip_uy_max_ref_m")),
        "Antoci, Gallati & Sibilla (2007) measured free-end displacement (peak; run to 0.2 s, past "
        "the measured peak at 0.162 s)", options={"t_end": 0.2}),
    "koyna-dam": Ladder(
        "mesh_size", (3.0, 2.0, 1.5), (),
        (("load factor at first growth", "load_factor_first_growth", "load_factor_first_growth", None),
         ("crack end", None, "crack_end", None)),
        "the finest rung (no published figure: self-convergence)",
        options={"reservoir": "hydrostatic"}, self_reference=True),
}

#: The acceptance bounds of the suite's validation tests (relative), where a quantity has one:
#: the precision table's float32 is the default where it keeps the error within them.
BOUNDS = {("hydrostatic-tank", "bottom load"): 0.01, ("dam-break", "P1 rise t*"): 0.25 / 2.619,
          ("dam-break", "P1 plateau t* 3-5"): 0.15}

#: Bytes a fluid particle and a solid DOF hold in a step (estimated: the neighbour list's
#: ~60 slots times ~20 live pair fields of 8 bytes for a particle; the block rows and
#: recycled corrections for a DOF) and what a dense factor adds below its size limit.
BYTES_PER_PARTICLE = 60 * 20 * 8
BYTES_PER_DOF = 2000 * 8
DENSE_MAX_DOFS = 2500


def available_bytes():
    """Half this machine's physical memory [bytes]."""
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2


def estimate_bytes(n_points, n_dof):
    """A step's working memory [bytes] for ``n_points`` fluid and wall particles and ``n_dof``
    solid DOFs."""
    dense = 8 * n_dof**2 if n_dof <= DENSE_MAX_DOFS else 0
    return BYTES_PER_PARTICLE * n_points + BYTES_PER_DOF * n_dof + dense


def _build(name, ladder, resolution):

    return jaxfsi.scenes.REGISTRY[name](**{ladder.key: resolution, **ladder.options})


def check_memory(plan):
    """Refuse (SystemExit) a plan whose finest rung would not fit, naming the estimate. The
    counts come from building each scene at its default ladder's coarsest rung (host arrays
    only, float64), scaled by the resolution squared."""
    import jax

    jax.config.update("jax_enable_x64", True)  # first-order covers are built only in float64
    limit = available_bytes()
    for name, ladder, rungs, _ in plan:
        coarse = ladder.rungs[0]
        scene = _build(name, ladder, coarse)
        solid = scene.solid
        n_points = 0 if scene.fluid is None else scene.fluid.structure.n_fluid + scene.fluid.structure.n_wall
        n_dof = solid.cover.n_patches * solid.structure.model.dofs_per_patch if solid is not None else 0
        for r in rungs:
            scale = (coarse / r) ** 2
            need = estimate_bytes(n_points * scale, n_dof * scale)
            if need > limit:
                raise SystemExit(
                    f"error_vs_runtime: {name} at {ladder.key} = {r} needs an estimated "
                    f"{need / 2**30:.1f} GiB (~{n_points * scale:.3g} particles, ~{n_dof * scale:.3g} DOFs) "
                    f"against "
                    f"{limit / 2**30:.1f} GiB (half this machine's memory); refused before running")


def _koyna_errors(rows):
    """Koyna has no published figure: each rung's load factor and crack end against the finest
    rung's (the end's distance over the finest crack's length)."""
    done = [r for r in rows if r["outcome"] == "stable"]
    if not done:
        return
    finest = min(done, key=lambda r: r["resolution"])
    for r in done:
        m, f = r["metrics"], finest["metrics"]
        lf, lf_ref = m.get("load_factor_first_growth"), f.get("load_factor_first_growth")
        r["errors"] = {"load_factor_first_growth": abs(lf - lf_ref) / lf_ref if lf and lf_ref else None,
                       "crack_end": math.hypot(m["crack_end_x_m"] - f["crack_end_x_m"],
                                               m["crack_end_y_m"] - f["crack_end_y_m"])
                       / f["crack_length_m"] if "crack_end_x_m" in m and "crack_end_x_m" in f else None}
        r["references"] = {"load_factor_first_growth": lf_ref, "crack_end": None}
        if r is finest:
            r["errors"] = {k: None for k in r["errors"]}


def worker(name, precision, rungs):
    """Run one scene's ladder in this process and print one JSON line a rung."""
    import jax

    jax.config.update("jax_enable_x64", precision == "float64")
    from jaxfsi.errors import CapacityError, SimulationError

    ladder = LADDERS[name]
    for r in rungs:
        row = {"resolution": r}
        try:
            scene = _build(name, ladder, r)
        except ValueError as err:
            row.update(outcome="refused", cause=str(err))
            print(json.dumps(row), flush=True)
            continue
        try:
            s = jaxfsi.simulate(scene, progress=False).summary
        except (SimulationError, CapacityError) as err:
            row.update(outcome="stopped", cause=str(err))
            print(json.dumps(row), flush=True)
            continue
        except ValueError as err:  # a metric this coarse a rung cannot give (too few probes)
            row.update(outcome="stopped", cause=f"no metric at this resolution: {err}")
            print(json.dumps(row), flush=True)
            continue
        m = dict(s["metrics"])
        if "midspan_deflection_solid_alone_m" in m:
            m["midspan_vs_solid_alone_rel_error"] = abs(m["midspan_deflection_m"]
                                                        / m["midspan_deflection_solid_alone_m"] - 1.0)
        row.update(outcome="stable" if s["finite"] else "silent_failure", cause="",
                   n_fluid=s["n_fluid"], n_dof=s.get("n_dof", 0), n_steps=s["n_steps"],
                   compile_s=s["compile_s"], run_s=s["run_s"],
                   metrics={k: v for k, v in m.items() if isinstance(v, (int, float)) or v is None})
        row["values"] = {key: m.get(value) if value else None for _, value, key, _ in ladder.quantities}
        row["errors"] = {key: m.get(key) for _, _, key, _ in ladder.quantities}
        row["references"] = {key: m.get(ref) if ref else None for _, _, key, ref in ladder.quantities}
        print(json.dumps(row), flush=True)


def run_ladder(name, precision, rungs, timeout):
    """The rungs' results from a worker process (a worker that dies is a row saying so)."""
    command = [sys.executable, __file__, "--worker", name, precision, ",".join(map(str, rungs))]
    rows, why = _results.json_lines(command, timeout)
    for r in rungs[len(rows):]:  # what the worker did not reach
        rows.append({"resolution": r, "outcome": "stopped", "cause": f"worker ended: {why or 'no output'}"})
    return rows


def observed_order(points):
    """Least-squares slope of log(error) against log(resolution) over (resolution, error)
    pairs with a positive error: the observed order of convergence (None under 2 points)."""
    pts = [(math.log(h), math.log(e)) for h, e in points if e and e > 0]
    if len(pts) < 2:
        return None
    n = len(pts)
    mx, my = sum(p[0] for p in pts) / n, sum(p[1] for p in pts) / n
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx if sxx else None


def difference_order(points):
    """The order p of f(h) = f0 + C h^p through the three finest (resolution, value) pairs
    (the successive differences' ratio, Richardson; bisection for unequal ratios): the
    order of convergence to the model's own limit, whatever the reference's distance from
    it. None under 3 points or where the differences do not shrink monotonically."""
    pts = sorted((h, v) for h, v in points if v is not None)[:3]
    if len(pts) < 3:
        return None
    (h3, f3), (h2, f2), (h1, f1) = pts  # h3 the finest
    if (f1 - f2) * (f2 - f3) <= 0 or abs(f1 - f2) <= abs(f2 - f3):
        return None
    target = (f1 - f2) / (f2 - f3)

    def ratio(p):
        return (h1**p - h2**p) / (h2**p - h3**p)

    lo, hi = 1e-3, 12.0
    if not ratio(lo) <= target <= ratio(hi):
        return None
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ratio(mid) < target else (lo, mid)
    return 0.5 * (lo + hi)


def flatten(name, precision, results):
    """One table row per (rung, quantity)."""
    ladder = LADDERS[name]
    rows = []
    for res in results:
        for label, _, key, _ in ladder.quantities:
            rows.append({"scene": name, "quantity": label, "precision": precision,
                         "resolution": res["resolution"], "resolution_key": ladder.key,
                         "n_fluid": res.get("n_fluid"), "n_dof": res.get("n_dof"),
                         "n_steps": res.get("n_steps"), "compile_s": res.get("compile_s"),
                         "run_s": res.get("run_s"), "value": res.get("values", {}).get(key),
                         "error": res.get("errors", {}).get(key),
                         "reference": res.get("references", {}).get(key),
                         "outcome": res["outcome"], "cause": res.get("cause", "")})
    return rows


def summarise(rows):
    """Per (scene, quantity, precision): the observed order, whether the error falls with every
    refinement, and the cheapest rung's and the finest rung's figures."""
    groups = {}
    for r in rows:
        groups.setdefault((r["scene"], r["quantity"], r["precision"]), []).append(r)
    out = []
    for (scene, quantity, precision), rs in groups.items():
        ok = sorted((r for r in rs if r["outcome"] == "stable" and r["error"] is not None),
                    key=lambda r: -r["resolution"])
        errors = [r["error"] for r in ok]
        out.append({"scene": scene, "quantity": quantity, "precision": precision,
                    "order": observed_order([(r["resolution"], r["error"]) for r in ok]),
                    "difference_order": difference_order([(r["resolution"], r["value"]) for r in ok]),
                    "decreasing": all(b < a for a, b in zip(errors, errors[1:])) if len(errors) > 1 else None,
                    "finest_error": errors[-1] if errors else None,
                    "outcomes": sorted({r["outcome"] for r in rs})})
    return out


#: Why an error does not fall with resolution, where it does not (read by the table).
WHY_NOT = {
    ("dam-break", "front vs Martin & Moyce"): "their column is twice as high as wide, the paper's half "
    "as high: the front's early acceleration differs by the shape, not the resolution",
    ("hydrostatic-plate", "deflection vs thin plate"): "converges to the 2D elastic plate's answer, "
    "~2 % softer than thin-plate theory (shear and the clamps), not to thin-plate theory",
    ("hydrostatic-plate", "deflection vs NMM plate alone"): "the coupling error is below the plate's "
    "ringing (~2e-6 m of 7.2e-5) from dx 0.05 on: what remains is the ringing's phase in the window",
    ("elastic-gate", "peak tip ux"): "above dx 2.5 mm the water on the gate's two sides reaches through "
    "the 5 mm gate (the scene warns): the coarse rungs are another model; and the reference is a "
    "measured peak, which the water's compressibility (c0) moves ~9 % (docs/validation.md, elastic gate)",
    ("elastic-gate", "peak tip uy"): "as peak tip ux",
    ("oscillating-plate", "period"): "the period rises with the mesh toward the model's limit, ~0.6 % "
    "above the reference formula's (Newmark's elongation at 50 steps a period, (2 pi / 50)^2 / 12 = "
    "1.3e-3, and the formula's thin-plate assumption at h/L = 0.1): the error changes sign between "
    "the middle and finest rungs",
}


def precision_table(rows):
    """Per (scene, quantity): float32 against float64 at the finest rung both ran stably, the
    run-time ratio there and the precision to use: float32 where its error there is within
    the quantity's acceptance bound (:data:`BOUNDS`), or, where float64 misses the bound too
    or there is none, within a tenth of float64's error (or 1e-3); float64 otherwise and
    where float32 is refused."""
    table = []
    keys = dict.fromkeys((r["scene"], r["quantity"]) for r in rows)
    for scene, quantity in keys:
        by = {(r["precision"], r["resolution"]): r for r in rows
              if (r["scene"], r["quantity"]) == (scene, quantity)}
        common = sorted({h for p, h in by if p == "float32"} & {h for p, h in by if p == "float64"})
        both = [h for h in common if all(by[(p, h)]["outcome"] == "stable" and by[(p, h)]["error"] is not None
                                         for p in ("float32", "float64"))]
        refused = next((by[k]["cause"] for k in by if k[0] == "float32" and by[k]["outcome"] != "stable"), "")
        if both:
            h = both[0]
            e32, e64 = by[("float32", h)]["error"], by[("float64", h)]["error"]
            bound = BOUNDS.get((scene, quantity))
            if bound is not None and e64 <= bound:
                keeps = e32 <= bound
            else:
                keeps = abs(e32 - e64) <= max(0.1 * e64, 1e-3)
            table.append({"scene": scene, "quantity": quantity, "resolution": h, "float32_error": e32,
                          "float64_error": e64, "bound": bound,
                          "time_ratio": by[("float64", h)]["run_s"] / by[("float32", h)]["run_s"],
                          "default": "float32" if keeps else "float64"})
        else:
            ran = {p for p, _ in by}
            default = ("float64" + (f" (float32: {refused[:70]})" if refused else "")
                       if ran == {"float32", "float64"} else f"not compared ({', '.join(sorted(ran))} only)")
            table.append({"scene": scene, "quantity": quantity, "resolution": None, "float32_error": None,
                          "float64_error": None, "bound": BOUNDS.get((scene, quantity)), "time_ratio": None,
                          "default": default})
    return table


def markdown(result):
    rows, summary = result["rows"], result["summary"]
    lines = ["# Error against run time", "",
             f"{result['date']}, {result['machine']}, jax {result['jax_version']}"
             + (" (--quick)" if result["quick"] else "")
             + "".join(f"; {', '.join(m['scenes'])} rerun {m['date']}" for m in result.get("merged", [])), "",
             "| scene | quantity | precision | resolution [m] | fluid particles | solid DOFs | steps | "
             "compile [s] | run [s] | error | reference | outcome |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def f(v, spec):  # None blank, a word ("every rung") as it is
        return "" if v is None else v if isinstance(v, str) else format(v, spec)

    shown = []  # a ladder that every rung refuses for one reason is one line
    for r in rows:
        group = [q for q in rows if (q["scene"], q["quantity"], q["precision"]) == (r["scene"], r["quantity"],
                                                                                  r["precision"])]
        if len({(q["outcome"], q["cause"]) for q in group}) == 1 and r["outcome"] == "refused":
            if r is group[0]:
                shown.append({**r, "resolution": "every rung"})
        else:
            shown.append(r)
    for r in shown:
        outcome = r["outcome"] if r["outcome"] == "stable" else f"{r['outcome']}: {r['cause'][:90]}"
        lines.append(f"| {r['scene']} | {r['quantity']} | {r['precision']} | {r['resolution_key']} "
                     f"{f(r['resolution'], '.4g')} | {f(r['n_fluid'], 'd')} | {f(r['n_dof'], 'd')} | "
                     f"{f(r['n_steps'], 'd')} | {f(r['compile_s'], '.1f')} | {f(r['run_s'], '.2f')} | "
                     f"{f(r['error'], '.2e')} | {f(r['reference'], '.4g')} | {outcome} |")
    lines += ["", "Observed order: the slope of log error against log resolution over the stable rungs "
              "(the order toward the reference), and from the three finest rungs' successive "
              "differences (toward the model's own limit: where the two differ, the reference is not "
              "the model's limit); whether the error falls with every refinement:", "",
              "| scene | quantity | precision | observed order (error) | order (successive differences) | "
              "falls every rung | finest error | why not |",
              "|---|---|---|---|---|---|---|---|"]
    for s in summary:
        if s["order"] is None and s["finest_error"] is None:
            continue  # nothing ran (refused in this precision)
        why = WHY_NOT.get((s["scene"], s["quantity"]), "") if s["decreasing"] is False else ""
        falls = {True: "yes", False: "no", None: ""}[s["decreasing"]]
        lines.append(f"| {s['scene']} | {s['quantity']} | {s['precision']} | {f(s['order'], '.2f')} | "
                     f"{f(s['difference_order'], '.2f')} | {falls} | {f(s['finest_error'], '.2e')} | {why} |")
    lines += ["", "Precision: float32 against float64 at each scene's finest rung "
              "both ran; float32 is the precision to use where its error there is within the suite's "
              "acceptance bound, or, where float64 misses it too or there is none, within a tenth of "
              "float64's error (or 1e-3); float64 otherwise:", "",
              "| scene | quantity | float32 error | float64 error | bound | float64 / float32 run time | "
              "precision |", "|---|---|---|---|---|---|---|"]
    for p in result["precision_table"]:
        lines.append(f"| {p['scene']} | {p['quantity']} | {f(p['float32_error'], '.2e')} | "
                     f"{f(p['float64_error'], '.2e')} | {f(p.get('bound'), '.3g')} | "
                     f"{f(p['time_ratio'], '.2f')} | {p['default']} |")
    lines += ["", "References: " + "; ".join(f"{k}: {v.reference}" for k, v in LADDERS.items()
                                              if k in {r['scene'] for r in rows}) + "."]
    return lines


def plot(result, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 6))
    orders = {(s["scene"], s["quantity"], s["precision"]): (s["order"], s["difference_order"])
              for s in result["summary"]}
    scenes = list(dict.fromkeys(k[0] for k in orders))  # a colour a scene, a marker a quantity
    markers = {}
    for scene, quantity, _ in orders:
        markers.setdefault((scene, quantity), "osd^v"[sum(k[0] == scene for k in markers) % 5])
    for (scene, quantity, precision), (order, by_differences) in orders.items():
        pts = sorted((r["run_s"], r["error"]) for r in result["rows"]
                     if (r["scene"], r["quantity"], r["precision"]) == (scene, quantity, precision)
                     and r["outcome"] == "stable" and r["error"])
        if not pts:
            continue
        label = (f"{scene}: {quantity} ({precision})" + (f", order {order:.2f}" if order is not None else "")
                 + (f" ({by_differences:.2f} by differences)" if by_differences is not None else ""))
        ax.loglog(*zip(*pts), marker=markers[(scene, quantity)], ls="-" if precision == "float64" else "--",
                  color=plt.cm.tab10(scenes.index(scene) % 10), label=label, ms=4)
    ax.set_xlabel("run time [s] (compile excluded)")
    ax.set_ylabel("relative error")
    ax.set_title("Error against run time (a colour a scene; float64 solid, float32 dashed)", fontsize=10)
    ax.legend(fontsize=6, loc="center left", bbox_to_anchor=(1.0, 0.5))
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def parse(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the quick subset (under 2 minutes)")
    parser.add_argument("--scenes", type=lambda s: s.split(","), default=None,
                        help=f"comma-separated subset of: {', '.join(LADDERS)}")
    parser.add_argument("--precision", choices=("float32", "float64", "both"), default="both")
    parser.add_argument("--ladder", action="append", default=[], metavar="SCENE=R1,R2,...",
                        help="the rungs of one scene (its resolution keyword's values)")
    parser.add_argument("--out", type=Path, default=_results.RESULTS, help="results folder")
    parser.add_argument("--timeout", type=float, default=3600.0, help="per ladder process [s]")
    parser.add_argument("--merge", action="store_true",
                        help="replace only the rows of the scenes and precisions run in the json in --out")
    parser.add_argument("--render", action="store_true",
                        help="only rewrite the md, csv and png from the json already in --out")
    args = parser.parse_args(argv)
    names = args.scenes or list(LADDERS)
    unknown = [n for n in names if n not in LADDERS]
    if unknown:
        parser.error(f"unknown scene {', '.join(unknown)}; the scenes are: {', '.join(LADDERS)}")
    custom = {}
    for item in args.ladder:
        name, _, values = item.partition("=")
        if name not in LADDERS:
            parser.error(f"--ladder: unknown scene {name!r}; the scenes are: {', '.join(LADDERS)}")
        try:
            custom[name] = tuple(sorted((float(v) for v in values.split(",")), reverse=True))
        except ValueError:
            parser.error(f"--ladder {item!r}: expected SCENE=R1,R2,... with numbers")
        if not all(v > 0 for v in custom[name]):
            parser.error(f"--ladder {item!r}: resolutions must be positive")
    plan = []
    for name in names:
        ladder = LADDERS[name]
        rungs = custom.get(name, ladder.quick if args.quick else ladder.rungs)
        precisions = [p for p in (ladder.quick_precisions if args.quick else ladder.precisions)
                      if args.precision in (p, "both")]
        if rungs and precisions:
            plan.append((name, ladder, rungs, precisions))
    if not plan:
        parser.error("nothing to run: no scene has rungs in this mode and precision")
    return args, plan


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--worker"]:
        name, precision, rungs = argv[1], argv[2], [float(v) for v in argv[3].split(",")]
        return worker(name, precision, rungs)
    args, plan = parse(argv)
    if args.render:
        result = json.loads((args.out / "error_vs_runtime.json").read_text())
        write(result, args.out)
        return 0
    check_memory(plan)
    rows = []
    for name, ladder, rungs, precisions in plan:
        for precision in precisions:
            results = run_ladder(name, precision, list(rungs), args.timeout)
            if ladder.self_reference:
                _koyna_errors(results)
            rows += flatten(name, precision, results)
            print(f"{name} ({precision}): " + ", ".join(
                f"{r['resolution']} {r['outcome']}" for r in results), file=sys.stderr, flush=True)
    result = {"benchmark": "error_vs_runtime", **_results.provenance(), "quick": args.quick,
              "precision": "float32 and float64 (per row)", "rows": rows}
    if args.merge:  # the other scenes' rows, as their last run left them
        old = json.loads((args.out / "error_vs_runtime.json").read_text())
        ran = {(r["scene"], r["precision"]) for r in rows}
        result = {**old, "rows": [r for r in old["rows"] if (r["scene"], r["precision"]) not in ran] + rows,
                  "merged": old.get("merged", []) + [{"scenes": sorted(f"{n} ({p})" for n, p in ran),
                                                      "date": result["date"]}]}
        order = list(LADDERS)
        result["rows"].sort(key=lambda r: order.index(r["scene"]))
    write(result, args.out)
    print("\n".join(markdown(result)))
    return 1 if any(r["outcome"] == "silent_failure" for r in rows) else 0


def write(result, out):
    """Complete ``result`` (its summary and precision table, from its rows) and write it
    as ``error_vs_runtime.{json,md,csv,png}`` in ``out``."""
    rows = result["rows"]
    result.update(summary=summarise(rows), precision_table=precision_table(rows))
    _results.save("error_vs_runtime", result, directory=out)  # the rows first: a failing table keeps them
    _results.save("error_vs_runtime", result, markdown(result), directory=out)
    with open(Path(out) / "error_vs_runtime.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    plot(result, Path(out) / "error_vs_runtime.png")


if __name__ == "__main__":
    sys.exit(main())
