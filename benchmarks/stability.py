"""Stability on stiff and extreme cases: each case ends stable (with its
error where it has a reference), stopped with a diagnosis (step, quantity, cause), or
failed silently (a run that finished without complaint though an independent check of its
result fails: a bug). Writes ``benchmarks/results/stability.{json,md,png}`` (rows
``case``, ``outcome``, ``cause``, ``step``, ``error``; the PNG maps stiffness ratio
E_s / (rho_f c0^2) against density ratio rho_s / rho_f, coloured by outcome, with the
default boundary and with eq. 10 loads).

The cases (float64):
- the map: the hydrostatic plate (dx 0.1 m, 0.5 s) over stiffness ratio 1e-2 .. 1e5 and
  density ratio 0.1 .. 10, with the default boundary (Adami's dummy particles, the pair
  forces' reactions as the solid's load) and with the remedy for light structures (the
  paper's virtual particles and eq. 10 loads, P h along the normal), the error its
  mid-span deflection against the same NMM plate alone under the same load, and the
  remedy's cost per step where both run;
- nu = 0.3, 0.45, 0.49, 0.499 (static cantilever, plane strain, linear covers): the
  locking error against Timoshenko;
- dt at 0.5, 0.9, 1.0 and 1.5 the bound on a dam break (H/12), 1.5 refused and then
  forced;
- coincident particles, all particles in one cell, a plate thinner than the particle
  spacing under a breaking column (particles that cross it counted), a 10 m water column
  on a steel plate, a crack cutting the whole structure (the hanging block) and its cut
  piece leaving the domain.

    python benchmarks/stability.py           # every case (about 20 minutes here)
    python benchmarks/stability.py --quick   # the fast cases (tests/test_stability.py's)
    python benchmarks/stability.py --quick --out /tmp/st   # results elsewhere
"""

import argparse
import json
import math
import re
import sys
import time
import warnings
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import _results
import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import numpy as np  # noqa: E402

import jaxfsi  # noqa: E402
from jaxfsi.errors import CapacityError  # noqa: E402
from jaxfsi.nmm.model import SolidModel  # noqa: E402

OUTCOMES = ("stable", "stopped", "silent_failure")
STIFFNESS_RATIOS = (1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3, 1e4, 1e5)
DENSITY_RATIOS = (0.1, 0.3, 1.0, 3.0, 10.0)
PLATE = {"width": 1.0, "water": 2.0, "dx": 0.1, "t_end": 0.5}


@dataclass
class Case:
    """A named run: ``build()`` returns the scene (a ValueError is a refusal),
    ``check(scene, result)`` returns (error or None, what an independent check found wrong
    or ""), ``fast``: in the quick set (and the test suite)."""

    name: str
    build: object
    check: object = None
    fast: bool = False
    n_steps: int | None = None
    info: dict | None = None


def _step_of(message):
    found = re.search(r"at step (\d+)", message)
    return int(found.group(1)) if found else None


def _finite_frames(result):
    """'' if every saved frame of the fluid (its active particles) and the solid is finite,
    else what is not."""
    for t, *fields in result.frames:  # (t, x, p, active) of a fluid; (t, u) of a solid alone
        if len(fields) == 3:
            active = np.asarray(fields[2])
            fields = [np.asarray(a)[active] for a in fields[:2]]
        if not all(np.all(np.isfinite(np.asarray(a))) for a in fields):
            return f"a non-finite value in the frame at t = {t:.4g} s"
    for t, u, _ in result.solid_frames:
        if not np.all(np.isfinite(np.asarray(u))):
            return f"a non-finite solid displacement in the frame at t = {t:.4g} s"
    return ""


def _row(case: Case, **values) -> dict:
    row = {"case": case.name, **(case.info or {}), "outcome": None, "cause": "", "step": None,
           "error": None, "run_s": None, "n_steps": None, "step_s": None}
    return {**row, **values}


def run(case: Case) -> dict:
    """Run ``case``; its row: ``case``, ``outcome``, ``cause``, ``step``, ``error``, ``run_s``,
    ``n_steps``, ``step_s`` and the case's ``info``."""
    row = _row(case)
    try:
        scene = case.build()
    except ValueError as err:
        return {**row, "outcome": "stopped", "step": 0, "cause": f"refused before running: {err}"}
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = jaxfsi.simulate(scene, n_steps=case.n_steps, progress=False)
        except (jaxfsi.SimulationError, CapacityError) as err:
            return {**row, "outcome": "stopped", "cause": str(err), "step": _step_of(str(err)),
                    "run_s": time.perf_counter() - start}
    s = result.summary
    row.update(run_s=s["run_s"], n_steps=s["n_steps"], step_s=s["run_s"] / max(s["n_steps"], 1),
               excluded=sum(s.get("excluded", {}).values()))
    problem = "" if s["finite"] else "the summary says non-finite"
    problem = problem or _finite_frames(result)
    error = None
    if case.check is not None and not problem:
        error, problem = case.check(scene, result)
    said = "; ".join(sorted({str(w.message).split(":")[0][:120] for w in caught
                             if not issubclass(w.category, DeprecationWarning)}))
    if problem:
        return {**row, "outcome": "silent_failure", "cause": problem + (f" (warned: {said})" if said else ""),
                "error": error}
    return {**row, "outcome": "stable", "cause": f"warned: {said}" if said else "", "error": error}


# -- the map: stiffness ratio x density ratio on the hydrostatic plate ------------------------------

def _plate_c0():
    return 10.0 * math.sqrt(9.81 * PLATE["water"])


def _plate_check(scene, result):
    """The mean mid-span deflection against the NMM plate alone under the same load (the
    coupling's error; plate theory's is the plate model's, ~2 % here)."""
    m = result.summary["metrics"]
    if m["solid_intrusions"]:
        return None, f"{m['solid_intrusions']} fluid particles inside the plate, not reported"
    error = abs(m["midspan_deflection_m"] / m["midspan_deflection_solid_alone_m"] - 1.0)
    if m["midspan_ringing_m"] > abs(m["midspan_deflection_solid_alone_m"]):
        static = m["midspan_deflection_solid_alone_m"]
        return error, (f"the plate rings {m['midspan_ringing_m']:.3g} m about a mean "
                       f"{m['midspan_deflection_m']:.3g} m (static {static:.3g} m): "
                       "a growing oscillation, not reported")
    return error, ""


#: what a light structure needs, by name: the fluid's impedance taken implicitly in the
#: solid's step (the fast wet modes, rho_s t < rho_f c0 dt), and with it the paper's single
#: layer with eq. 10 loads and more of Newmark's dissipation (gamma 0.7 for the scene's 0.6:
#: the one-step lag of the water's compressibility, a negative damping ~ k_f dt, against
#: Newmark's ~ (gamma - 1/2) dt k_s, for the slow modes of a soft plate)
REMEDIES = {
    "none": {},
    "impedance": {"interface_impedance": True},
    "eq. 10 + impedance, gamma 0.7": {"wall_model": "virtual", "load_model": "pressure",
                                      "interface_impedance": True, "newmark_gamma": 0.7},
}


def static_sag(E, rho_s):
    """Plate theory's mid-span deflection [m] of the map's plate (its static answer)."""
    from jaxfsi.scenes.hydrostatic_plate import midspan_deflection

    return midspan_deflection(PLATE["width"], PLATE["water"], 0.05, E, 0.3, 1000.0, rho_s, 9.81)


def plate_case(stiffness, density, remedy):
    """The hydrostatic plate at E = stiffness rho_f c0^2 (None: the scene's aluminium, 3.4e4)
    and rho_s = density rho_f, with the ``remedy`` named in :data:`REMEDIES`."""
    E = 67.5e9 if stiffness is None else stiffness * 1000.0 * _plate_c0() ** 2
    rho_s = density * 1000.0
    stiffness = E / (1000.0 * _plate_c0() ** 2)
    name = f"plate E/(rho c0^2)={stiffness:.3g} rho_s/rho_f={density:g}" + ("" if remedy == "none" else
                                                                           f" {remedy}")
    options = {"E": E, "rho_s": rho_s, **REMEDIES[remedy], **PLATE}
    return Case(name, lambda: jaxfsi.scenes.hydrostatic_plate(**options), _plate_check,
                fast=(E, density) == (67.5e9, 0.1),
                info={"group": "map", "stiffness_ratio": stiffness, "density_ratio": density,
                      "remedy": remedy, "static_sag_m": static_sag(E, rho_s)})


# -- the solid alone: nearly incompressible -----------------------------------------------------------

def poisson_case(nu):
    def build():
        return jaxfsi.scenes.cantilever(nu=nu, plane="strain", mesh_size=0.025)

    def check(scene, result):
        error = result.summary["metrics"]["tip_deflection_rel_error"]
        return error, "" if np.isfinite(error) else "a non-finite tip deflection, not reported"

    return Case(f"cantilever nu={nu}", build, check, fast=nu == 0.3, info={"group": "poisson", "nu": nu})


# -- the time step ------------------------------------------------------------------------------------

def _dam_break(**kw):
    return jaxfsi.scenes.dam_break(dx=0.05, **kw)


def dt_case(factor, force):
    def build():
        bound = _dam_break().dt_bound
        return _dam_break(dt=factor * bound, force_dt=force)

    def check(scene, result):
        m = result.summary["metrics"]
        if m["wall_crossings"]:
            return None, f"{m['wall_crossings']} particles beyond the walls, not reported"
        return m["p1_rise_tstar_rel_error"], ""

    label = f"dam break dt={factor}x bound" + (" forced" if force else "")
    return Case(label, build, check, fast=factor in (1.5, 3.0), info={"group": "dt", "dt_factor": factor})


# -- degenerate particle sets ------------------------------------------------------------------------

def _tank(**kw):
    return jaxfsi.scenes.hydrostatic_tank(dx=0.05, depth=0.3, walls="rigid", t_end=0.2, **kw)


def coincident_case():
    def build():
        scene = _tank()
        return eqx.tree_at(lambda s: s.fluid.x, scene, scene.fluid.x.at[1].set(scene.fluid.x[0]))

    return Case("coincident particles", build, fast=True, info={"group": "degenerate"})


def one_cell_case():
    def build():
        scene = _tank()
        n = scene.fluid.x.shape[0]
        squeezed = 0.25 + 1e-3 * np.stack([np.arange(n) % 7, np.arange(n) // 7], 1)  # 7 mm x 9 mm
        return eqx.tree_at(lambda s: s.fluid.x, scene, scene.fluid.x.at[:].set(squeezed))

    return Case("all particles in one cell", build, fast=True, info={"group": "degenerate"})


# -- violent and heavy loads, fracture ----------------------------------------------------------------

def column_on_steel_case():
    def build():
        return jaxfsi.scenes.hydrostatic_plate(water=10.0, dx=0.1, E=2.0e11, rho_s=7850.0, t_end=0.3)

    return Case("10 m water column on a 0.05 m steel plate", build, _plate_check, info={"group": "load"})


#: the thin-plate impact: a 0.6 m column 0.4 m wide breaking on a steel plate 0.3 m tall, 6 mm thick
#: (less than the particle spacing, 0.02 m), clamped at the floor of a 1.6 m tank
THIN = {"dx": 0.02, "x": 1.0, "thickness": 0.006, "height": 0.3, "tank": (1.6, 1.0), "column": (0.4, 0.6)}


def _thin_plate_scene():
    from jaxfsi.nmm import cover as nmm_cover
    from jaxfsi.nmm import dynamics, elastic
    from jaxfsi.nmm import scene as nmm_scene

    x0, t, top = THIN["x"], THIN["thickness"], THIN["height"]
    (length, height), (width, water), dx = THIN["tank"], THIN["column"], THIN["dx"]
    mesh = nmm_cover.structured_mesh((x0, 0.0), (x0 + t, top), t, origin=(x0, 0.0))
    body = nmm_cover.build_cover(mesh, jaxfsi.rectangle(x0, 0.0, x0 + t, top))
    model = SolidModel(order=0, plane="strain")
    fixed = np.zeros((body.n_patches, 2), bool)
    fixed[nmm_scene.patches_on(body, (x0, 0.0), (x0 + t, 0.0))] = True
    c0 = 10.0 * math.sqrt(9.81 * water)
    solid = jaxfsi.make_solid_scene(
        "thin-plate", cover=body, model=model, material=elastic.Material(E=2e11, nu=0.3, rho=7850.0),
        fixed=fixed, scheme=dynamics.dissipative(0.6), dt=1e-4, t_end=1.0)
    # each side its own layers (the plate is thinner than dx); its 6 mm top, shorter than dx, gets none
    faces = [np.array([[x0, 0.0], [x0, top]]), np.array([[x0 + t, top], [x0 + t, 0.0]])]
    tank = np.array([[0.0, height], [0.0, 0.0], [length, 0.0], [length, height]])
    return jaxfsi.make_scene(
        "thin-plate-impact", dx=dx, fluid=[jaxfsi.rectangle(0.0, 0.0, width, water)],
        walls=[tank[:2], np.array([[0.0, 0.0], [x0, 0.0]]), np.array([[x0 + t, 0.0], [length, 0.0]]),
               tank[2:]],
        lower=(-0.1, -0.1), upper=(length + 0.1, height + 0.1),
        params=jaxfsi.Params(c0=c0, alpha=0.05, gravity=(0.0, -9.81)),
        initial_pressure=lambda x: 1000.0 * 9.81 * np.clip(water - x[:, 1], 0.0, None),
        v_ref=2.0 * math.sqrt(9.81 * water), t_end=0.8,
        sph=jaxfsi.SPHOptions(jaxfsi.WendlandC2(), h_factor=1.3, wall_model=jaxfsi.DummyParticles(),
                              delta_sph=True),
        search=jaxfsi.SearchOptions(max_neighbors=90, cell_capacity=40),
        solid=solid, wetted=faces, interface=jaxfsi.InterfaceOptions("reaction"), save_every=10)


def _inside_thin_plate(scene, result):
    """The most fluid particles inside the deformed plate in a saved frame: between its two
    faces (each sampled every millimetre of height and moved by the solid's displacement
    there) and below its top: geometry, independent of the run's own ``solid_intrusions``."""
    from jaxfsi.nmm import elastic

    x0, t, top = THIN["x"], THIN["thickness"], THIN["height"]
    y = np.linspace(0.0, top, int(top / 1e-3) + 1)
    faces = [np.stack([np.full_like(y, x), y], 1) for x in (x0 + 1e-9, x0 + t - 1e-9)]
    model = scene.solid.structure.model
    points = [elastic.probe(scene.solid.cover, f) for f in faces]
    worst = 0
    for (_, x, _, active), (_, u, _) in zip(result.frames, result.solid_frames):
        left, right = (f + np.asarray(elastic.displacement(model, P, u)) for f, P in zip(faces, points))
        x = np.asarray(x)[np.asarray(active)]
        low = x[x[:, 1] < top]
        lo = np.interp(low[:, 1], left[:, 1], left[:, 0])
        hi = np.interp(low[:, 1], right[:, 1], right[:, 0])
        worst = max(worst, int(np.sum((low[:, 0] > lo) & (low[:, 0] < hi))))
    return worst


def thin_plate_case():
    """Particles that cross the plate below its top (between two saved frames, 10 steps apart,
    from one side of it to the other with neither end above its top less a spacing): a count
    the run does not report, so any is a silent failure."""
    def check(scene, result):
        x0, t, top, dx = THIN["x"], THIN["thickness"], THIN["height"], THIN["dx"]
        crossed = 0
        for (_, a, _, on_a), (_, b, _, on_b) in zip(result.frames, result.frames[1:]):
            a, b = np.asarray(a), np.asarray(b)
            low = (a[:, 1] < top - dx) & (b[:, 1] < top - dx) & np.asarray(on_a) & np.asarray(on_b)
            crossed += int(np.sum(low & (((a[:, 0] < x0) & (b[:, 0] > x0 + t)) |
                                         ((a[:, 0] > x0 + t) & (b[:, 0] < x0)))))
        intruded = _inside_thin_plate(scene, result)
        if crossed or intruded:
            return float(crossed), (f"{crossed} particle crossings through the plate and {intruded} "
                                    "inside it, not reported")
        return 0.0, ""

    return Case("a steel plate thinner than the spacing under a breaking column", _thin_plate_scene, check,
                info={"group": "load"})


def crack_through_case(t_end, name):
    def build():
        return jaxfsi.scenes.hanging_block(t_end=t_end)

    def check(scene, result):
        intruded = result.summary["metrics"]["solid_intrusions"]
        return None, f"{intruded} fluid particles inside the block, not reported" if intruded else ""

    return Case(name, build, check, info={"group": "fracture"})


def cases(quick):
    everything = [plate_case(s, d, c) for c in REMEDIES for d in DENSITY_RATIOS for s in STIFFNESS_RATIOS]
    everything += [plate_case(None, 0.1, c) for c in REMEDIES]
    everything += [dt_case(f, False) for f in (0.5, 0.9, 1.0, 1.5)]
    everything += [dt_case(f, True) for f in (1.5, 2.0, 3.0)]
    everything += [coincident_case(), one_cell_case(), column_on_steel_case(), thin_plate_case(),
                   crack_through_case(0.25, "crack cutting the whole structure (hanging block)"),
                   crack_through_case(0.6, "the cut piece falling out of the domain (hanging block)")]
    everything += [poisson_case(nu) for nu in (0.3, 0.45, 0.49, 0.499)]
    return [c for c in everything if c.fast or not quick]


def markdown(result):
    lines = ["# Stability on stiff and extreme cases", "",
             f"{result['date']}, {result['machine']}, jax {result['jax_version']}, float64"
             + (" (--quick)" if result["quick"] else ""), "",
             "| case | outcome | step | error | step [ms] | cause |", "|---|---|---|---|---|---|"]
    for r in result["rows"]:
        err = "" if r["error"] is None else f"{r['error']:.3g}"
        ms = "" if r["step_s"] is None else f"{1e3 * r['step_s']:.2f}"
        step = "" if r["step"] is None else str(r["step"])
        lines.append(f"| {r['case']} | {r['outcome']} | {step} | {err} | {ms} | {r['cause'][:160]} |")
    counts = {o: sum(r["outcome"] == o for r in result["rows"]) for o in OUTCOMES}
    lines += ["", "Outcomes: " + ", ".join(f"{v} {k}" for k, v in counts.items()) + "."]
    light = sorted((r for r in result["rows"] if r.get("group") == "map" and r["density_ratio"] == 0.1),
                   key=lambda r: r["stiffness_ratio"])
    stiffness = sorted({r["stiffness_ratio"] for r in light})
    if light:
        lines += ["", "The light plate (rho_s / rho_f = 0.1) by remedy, stiffness ratio across (outcome, "
                  "error against the plate alone; plate theory's static sag in the last row):", "",
                  "| remedy | " + " | ".join(f"{s:.3g}" for s in stiffness) + " |",
                  "|---" * (1 + len(stiffness)) + "|"]
        for remedy in REMEDIES:
            cells = [_cell(r) for r in light if r["remedy"] == remedy]
            lines.append(f"| {remedy} | " + " | ".join(cells) + " |")
        sags = {r["stiffness_ratio"]: r["static_sag_m"] for r in light}
        lines.append("| static sag [m] | " + " | ".join(f"{sags[s]:.2g}" for s in stiffness) + " |")
    timing = result.get("remedy_timing") or {}
    if "ratio" in timing:
        lines += ["", f"Each remedy's cost, step time side by side in one process ({timing['scene']}, the "
                  "fastest of 3 interleaved runs):", "", "| remedy | step [ms] | ratio to none |",
                  "|---|---|---|"]
        for name, step_s in timing["step_s"].items():
            lines.append(f"| {name} | {1e3 * step_s:.3f} | {timing['ratio'][name]:.3f} |")
    if result.get("remedy_cost"):
        lines += ["", "Where the plate runs both with a remedy and without, the deflection's error against "
                  "the plate alone both ways (and the step-time ratio of the two map runs: cases ran two at "
                  "a time, so it is noisy; the side-by-side figure is above):", "",
                  "| remedy | stiffness ratio | density ratio | step ratio | error without | error with |",
                  "|---|---|---|---|---|---|"]
        for c in result["remedy_cost"]:
            lines.append(f"| {c['remedy']} | {c['stiffness_ratio']:.3g} | {c['density_ratio']:g} | "
                         f"{c['step_ratio']:.3f} | {c['error_without']:.3g} | {c['error_with']:.3g} |")
    return lines


def _cell(row):
    if row["outcome"] == "stable":
        return f"stable {row['error']:.2g}"
    return f"{row['outcome']} (step {row['step']})"


def remedy_cost(rows):
    plain = {(r["stiffness_ratio"], r["density_ratio"]): r for r in rows
             if r.get("group") == "map" and r["remedy"] == "none"}
    out = []
    for r in rows:
        if r.get("group") != "map" or r["remedy"] == "none":
            continue
        p = plain.get((r["stiffness_ratio"], r["density_ratio"]))
        if p and p["outcome"] == r["outcome"] == "stable" and p["step_s"] and r["step_s"]:
            out.append({"remedy": r["remedy"], "stiffness_ratio": r["stiffness_ratio"],
                        "density_ratio": r["density_ratio"], "step_ratio": r["step_s"] / p["step_s"],
                        "error_without": p["error"], "error_with": r["error"]})
    return out


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"stable": "tab:green", "stopped": "tab:orange", "silent_failure": "tab:red"}
    titles = {"none": "dummy particles, reactions", "impedance": "dummy particles, reactions, impedance",
              "eq. 10 + impedance, gamma 0.7": "virtual particles, eq. 10, impedance, gamma 0.7"}
    fig, axes = plt.subplots(1, len(REMEDIES), figsize=(5.2 * len(REMEDIES), 4.5), sharey=True)
    for ax, remedy in zip(axes, REMEDIES):
        for r in rows:
            if r.get("group") == "map" and r["remedy"] == remedy:
                ax.scatter(r["stiffness_ratio"], r["density_ratio"], s=120, c=colours[r["outcome"]],
                           edgecolors="k")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("stiffness ratio E_s / (rho_f c0^2)")
        ax.set_title(titles[remedy], fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("density ratio rho_s / rho_f")
    for name, colour in colours.items():
        axes[-1].scatter([], [], c=colour, edgecolors="k", label=name)
    axes[-1].legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def remedy_timing(repeats=3, n_steps=400):
    """Each remedy's step time on the aluminium plate (rho_s / rho_f = 2.7, where all of them
    run), measured side by side in this one process (the runs interleaved, the fastest of
    ``repeats`` kept): ``{remedy: step_s}`` and each one's ratio to the default's."""
    def step_time(scene):
        s = jaxfsi.simulate(scene, n_steps=n_steps, progress=False).summary
        return s["run_s"] / s["n_steps"]

    timers = {name: (lambda scene=jaxfsi.scenes.hydrostatic_plate(**{**PLATE, **options}): step_time(scene))
              for name, options in REMEDIES.items()}
    best = {name: min(t) for name, t in _results.interleaved(timers, repeats).items()}
    return {"scene": "hydrostatic plate, aluminium (E/(rho c0^2) 3.4e4, rho_s/rho_f 2.7), dx 0.1",
            "step_s": best, "ratio": {name: best[name] / best["none"] for name in best}}


def worker(index, quick):
    """Run case ``index`` of :func:`cases` in this process; print its row as one JSON line."""
    print(json.dumps(run(cases(quick)[index])), flush=True)


def run_in_process(index, case, quick, timeout):
    """Case ``index``'s row from a process of its own (each case compiles its own programs:
    dozens in one process exhaust its code mappings); a process that dies is a row saying so."""
    command = [sys.executable, __file__, "--worker", str(index)] + (["--quick"] if quick else [])
    rows, why = _results.json_lines(command, timeout)
    if rows:
        return rows[-1]
    return _row(case, outcome="stopped", cause=f"process ended: {why or 'no output'}")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the fast cases only")
    parser.add_argument("--out", type=Path, default=_results.RESULTS, help="results folder")
    parser.add_argument("--jobs", type=int, default=1, help="cases run at once (default 1)")
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds a case may take")
    parser.add_argument("--worker", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--timing", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--merge", metavar="TEXT",
                        help="rerun only the cases whose name contains TEXT; their rows replace those in "
                             "the results already there (the rest, and the timing, kept)")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1, got {args.jobs}")
    if args.worker is not None:
        return worker(args.worker, args.quick)
    if args.timing:
        print(json.dumps(remedy_timing()), flush=True)
        return 0
    todo = cases(args.quick)
    rows = [None] * len(todo)
    timing = {}
    if args.merge is not None:
        before = json.loads((args.out / "stability.json").read_text())
        kept = {r["case"]: r for r in before["rows"]}
        timing = before.get("remedy_timing", {})
        rows = [None if args.merge in c.name else kept.get(c.name) for c in todo]
        if all(r is not None for r in rows):
            parser.error(f"no case's name contains {args.merge!r}")

    def save():  # after every case: a run cut short keeps what it measured
        done = [r for r in rows if r is not None]
        result = {"benchmark": "stability", **_results.provenance(), "precision": "float64",
                  "quick": args.quick, "jobs": args.jobs, "rows": done, "remedy_cost": remedy_cost(done),
                  "remedy_timing": timing}
        _results.save("stability", result, markdown(result), directory=args.out)
        return result

    with ThreadPoolExecutor(args.jobs) as pool:
        futures = {pool.submit(run_in_process, i, c, args.quick, args.timeout): i for i, c in enumerate(todo)
                   if rows[i] is None}
        for future in as_completed(futures):
            i = futures[future]
            rows[i] = future.result()
            print(f"{todo[i].name}: {rows[i]['outcome']} {rows[i]['cause'][:100]}", file=sys.stderr,
                  flush=True)
            save()
    if not (args.quick or args.merge):  # alone on the machine, after the cases
        measured, why = _results.json_lines([sys.executable, __file__, "--timing"], None)
        timing.update(measured[-1] if measured and why is None else {"error": why or "no output"})
    result = save()
    plot(result["rows"], args.out / "stability.png")
    print("\n".join(markdown(result)))
    return 1 if any(r["outcome"] == "silent_failure" for r in result["rows"]) else 0


if __name__ == "__main__":
    sys.exit(main())
