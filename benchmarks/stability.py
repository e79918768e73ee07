"""Stability on stiff and extreme cases (issue 7, build 3): each case ends stable (with its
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
- dt at 0.5, 0.9, 1.0 and 1.5 the bound on a dam break (H/12.5), 1.5 refused and then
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
import math
import re
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import _results
import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import numpy as np  # noqa: E402

import jaxfsi  # noqa: E402
from jaxfsi.nmm import run as nmm_run  # noqa: E402
from jaxfsi.sph.neighbors import CapacityError  # noqa: E402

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
    """'' if every saved frame of the fluid and the solid is finite, else what is not."""
    for t, x, p, active in result.frames:
        if not (np.all(np.isfinite(np.asarray(x)[np.asarray(active)])) and
                np.all(np.isfinite(np.asarray(p)[np.asarray(active)]))):
            return f"a non-finite fluid particle in the frame at t = {t:.4g} s"
    for t, u, _ in result.solid_frames:
        if not np.all(np.isfinite(np.asarray(u))):
            return f"a non-finite solid displacement in the frame at t = {t:.4g} s"
    return ""


def run(case: Case) -> dict:
    """Run ``case``; its row: ``case``, ``outcome``, ``cause``, ``step``, ``error``, ``run_s``,
    ``n_steps``, ``step_s`` and the case's ``info``."""
    row = {"case": case.name, **(case.info or {}), "outcome": None, "cause": "", "step": None,
           "error": None, "run_s": None, "n_steps": None, "step_s": None}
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
    row.update(run_s=s["run_s"], n_steps=s["n_steps"], step_s=s["run_s"] / max(s["n_steps"], 1))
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


#: the remedy for a light structure: the paper's single layer and eq. 10 loads
EQ10 = {"wall_model": "virtual", "load_model": "pressure"}


def plate_case(stiffness, density, remedy):
    """The hydrostatic plate at E = stiffness rho_f c0^2 (None: the scene's aluminium, 3.4e4)
    and rho_s = density rho_f; ``remedy``: eq. 10 loads on virtual particles instead of the
    default dummy particles' reactions."""
    E = 67.5e9 if stiffness is None else stiffness * 1000.0 * _plate_c0() ** 2
    rho_s = density * 1000.0
    stiffness = E / (1000.0 * _plate_c0() ** 2)
    name = f"plate E/(rho c0^2)={stiffness:.3g} rho_s/rho_f={density:g}" + (" eq. 10" if remedy else "")
    options = {"E": E, "rho_s": rho_s, **(EQ10 if remedy else {}), **PLATE}
    return Case(name, lambda: jaxfsi.scenes.hydrostatic_plate(**options), _plate_check,
                fast=(E, density) == (67.5e9, 0.1),
                info={"group": "map", "stiffness_ratio": stiffness, "density_ratio": density,
                      "remedy": "eq. 10 loads" if remedy else "none"})


# -- the solid alone: nearly incompressible -----------------------------------------------------------

def poisson_case(nu):
    def build():
        return jaxfsi.scenes.cantilever(nu=nu, plane="strain", mesh_size=0.025)

    def check(scene, result):
        return result.summary["metrics"]["tip_deflection_rel_error"], ""

    return Case(f"cantilever nu={nu}", build, check, info={"group": "poisson", "nu": nu})


def _solid_run(case: Case) -> dict:
    """A solid-only case (``nmm_run.simulate``): stable with its error, or stopped."""
    row = {"case": case.name, **(case.info or {}), "outcome": "stable", "cause": "", "step": None,
           "error": None, "run_s": None, "n_steps": None, "step_s": None}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = nmm_run.simulate(case.build()).summary
    finite = all(np.isfinite(v) for v in s["metrics"].values() if isinstance(v, float))
    said = "; ".join(str(w.message) for w in caught if not issubclass(w.category, DeprecationWarning))
    row.update(error=s["metrics"]["tip_deflection_rel_error"], run_s=s["run_s"], n_steps=s["n_steps"],
               cause=f"warned: {said}" if said else "")
    if not finite:
        row.update(outcome="silent_failure", cause="a non-finite metric")
    return row


# -- the time step ------------------------------------------------------------------------------------

def _dam_break(**kw):
    return jaxfsi.scenes.dam_break(dx=0.048, **kw)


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
    return Case(label, build, check, fast=factor == 1.5, info={"group": "dt", "dt_factor": factor})


# -- degenerate particle sets ------------------------------------------------------------------------

def _tank(**kw):
    return jaxfsi.scenes.hydrostatic_tank(dx=0.05, depth=0.3, walls="rigid", t_end=0.2, **kw)


def coincident_case():
    def build():
        scene = _tank()
        return eqx.tree_at(lambda s: s.fluid_x, scene, scene.fluid_x.at[1].set(scene.fluid_x[0]))

    return Case("coincident particles", build, fast=True, info={"group": "degenerate"})


def one_cell_case():
    def build():
        scene = _tank()
        n = scene.fluid_x.shape[0]
        squeezed = 0.25 + 1e-3 * np.stack([np.arange(n) % 7, np.arange(n) // 7], 1)  # 7 mm x 9 mm
        return eqx.tree_at(lambda s: s.fluid_x, scene, scene.fluid_x.at[:].set(squeezed))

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

    x0, t, top = THIN["x"], THIN["thickness"], THIN["height"]
    (length, height), (width, water), dx = THIN["tank"], THIN["column"], THIN["dx"]
    mesh = nmm_cover.structured_mesh((x0, 0.0), (x0 + t, top), t, origin=(x0, 0.0))
    body = nmm_cover.build_cover(mesh, jaxfsi.rectangle(x0, 0.0, x0 + t, top))
    model = elastic.SolidModel(order=0, plane="strain")
    fixed = np.zeros((body.n_patches, 2), bool)
    fixed[nmm_run.patches_on(body, (x0, 0.0), (x0 + t, 0.0))] = True
    c0 = 10.0 * math.sqrt(9.81 * water)
    solid = nmm_run.make_solid_scene(
        "thin-plate", cover=body, model=model, material=elastic.Material(E=2e11, nu=0.3, rho=7850.0),
        fixed=fixed, scheme=dynamics.dissipative(0.6), dt=1e-4, t_end=1.0)
    face = np.array([[x0, 0.0], [x0, top], [x0 + t, top], [x0 + t, 0.0]])
    tank = np.array([[0.0, height], [0.0, 0.0], [length, 0.0], [length, height]])
    return jaxfsi.make_scene(
        "thin-plate-impact", dx=dx, fluid=[jaxfsi.rectangle(0.0, 0.0, width, water)],
        walls=[tank[:2], np.array([[0.0, 0.0], [x0, 0.0]]), np.array([[x0 + t, 0.0], [length, 0.0]]),
               tank[2:]],
        lower=(-0.1, -0.1), upper=(length + 0.1, height + 0.1),
        params=jaxfsi.Params(c0=c0, alpha=0.05, gravity=(0.0, -9.81)),
        initial_pressure=lambda x: 1000.0 * 9.81 * np.clip(water - x[:, 1], 0.0, None),
        v_ref=2.0 * math.sqrt(9.81 * water), t_end=0.8, kernel=jaxfsi.WendlandC2(), h_factor=1.3,
        wall_model=jaxfsi.DummyParticles(), delta_sph=True, solid=solid, wetted=[face],
        load_model="reaction", save_every=10)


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
        intruded = result.summary["metrics"]["solid_intrusions"]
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
    everything = [plate_case(s, d, c) for c in (False, True)
                  for d in DENSITY_RATIOS for s in STIFFNESS_RATIOS]
    everything += [plate_case(None, 0.1, False), plate_case(None, 0.1, True)]
    everything += [dt_case(f, False) for f in (0.5, 0.9, 1.0, 1.5)]
    everything += [dt_case(f, True) for f in (1.5, 2.0, 3.0)]
    everything += [coincident_case(), one_cell_case(), column_on_steel_case(), thin_plate_case(),
                   crack_through_case(0.25, "crack cutting the whole structure (hanging block)"),
                   crack_through_case(0.6, "the cut piece falling out of the domain (hanging block)")]
    solids = [poisson_case(nu) for nu in (0.3, 0.45, 0.49, 0.499)]
    if quick:
        return [c for c in everything if c.fast], solids[:1]
    return everything, solids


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
    if result.get("remedy_cost"):
        lines += ["", "The remedy's cost where the plate runs both ways (step time with eq. 10 loads over "
                  "the default's, and the deflection's error against the plate alone both ways):", "",
                  "| stiffness ratio | density ratio | step ratio | error without | error with |",
                  "|---|---|---|---|---|"]
        for c in result["remedy_cost"]:
            lines.append(f"| {c['stiffness_ratio']:g} | {c['density_ratio']:g} | {c['step_ratio']:.3f} | "
                         f"{c['error_without']:.3g} | {c['error_with']:.3g} |")
    return lines


def remedy_cost(rows):
    plain = {(r["stiffness_ratio"], r["density_ratio"]): r for r in rows
             if r.get("group") == "map" and r["remedy"] == "none"}
    out = []
    for r in rows:
        if r.get("group") != "map" or r["remedy"] == "none":
            continue
        p = plain.get((r["stiffness_ratio"], r["density_ratio"]))
        if p and p["outcome"] == r["outcome"] == "stable" and p["step_s"] and r["step_s"]:
            out.append({"stiffness_ratio": r["stiffness_ratio"], "density_ratio": r["density_ratio"],
                        "step_ratio": r["step_s"] / p["step_s"], "error_without": p["error"],
                        "error_with": r["error"]})
    return out


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"stable": "tab:green", "stopped": "tab:orange", "silent_failure": "tab:red"}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for ax, remedy in zip(axes, ("none", "eq. 10 loads")):
        for r in rows:
            if r.get("group") == "map" and r["remedy"] == remedy:
                ax.scatter(r["stiffness_ratio"], r["density_ratio"], s=120, c=colours[r["outcome"]],
                           edgecolors="k")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("stiffness ratio E_s / (rho_f c0^2)")
        ax.set_title("hydrostatic plate, " + ("dummy particles, reactions" if remedy == "none"
                                              else "virtual particles, eq. 10 loads"))
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("density ratio rho_s / rho_f")
    for name, colour in colours.items():
        axes[1].scatter([], [], c=colour, edgecolors="k", label=name)
    axes[1].legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the fast cases only")
    parser.add_argument("--out", type=Path, default=_results.RESULTS, help="results folder")
    args = parser.parse_args(argv)
    fluid, solids = cases(args.quick)
    rows = []

    def save():  # after every case: a run cut short keeps what it measured
        result = {"benchmark": "stability", **_results.provenance(), "precision": "float64",
                  "quick": args.quick, "rows": rows, "remedy_cost": remedy_cost(rows)}
        _results.save("stability", result, markdown(result), directory=args.out)
        return result

    for case in fluid:
        rows.append(run(case))
        print(f"{case.name}: {rows[-1]['outcome']} {rows[-1]['cause'][:100]}", file=sys.stderr, flush=True)
        jax.clear_caches()  # each case is its own program: dozens of them exhaust the process's mappings
        save()
    rows += [_solid_run(case) for case in solids]
    result = save()
    plot(rows, args.out / "stability.png")
    print("\n".join(markdown(result)))
    return 1 if any(r["outcome"] == "silent_failure" for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
