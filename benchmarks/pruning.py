"""What a step pays for (issue 7, build 4), timed side by side in one process (alternating
repeats, best of each). Writes ``benchmarks/results/pruning.{json,md}``:

- ``rows`` (``scene``, ``pruned_step_s``, ``general_step_s``, ``ratio``): each scene's step
  as the builder prunes it against the same physics with the unused part forced on but
  inert: the dam break (rigid walls) beside a small NMM block held in the air above the
  water (a coupled step: Newmark, CG, virtual particles that meet no fluid); the dynamic
  cantilever in a coupled scene with a puddle of water far from it (a fluid step, cell
  list and all, on a few particles). What pruning saves.
- ``purpose_built`` (``scene``, ``builder_step_s``, ``purpose_built_step_s``, ``ratio``,
  ``max_difference``): the builder's step of a fluid-only and a solid-only scene against a
  step written out by hand for that scene alone (``benchmarks/purpose_built.py``), which
  reproduces the builder's run (``max_difference``, relative); the issue's bound: within
  5 %. What the builder's generality costs.

    python benchmarks/pruning.py           # dam break H/50, 1000 steps, 3 repeats (float64)
    python benchmarks/pruning.py --quick   # H/25, 200 steps, 2 repeats
"""

import argparse
import time

import _results
import numpy as np
import purpose_built
from coupled_step import _runner  # a compiled chunk of fluid/coupled steps and its timer


def _timer(run, *args):
    """``run`` compiled (jitted, called once) and a function timing one call of it [s]."""
    import jax

    run = jax.jit(run)
    jax.block_until_ready(run(*args))

    def timed():
        t0 = time.perf_counter()
        jax.block_until_ready(run(*args))
        return time.perf_counter() - t0

    return timed


def _best(pairs, repeats):
    """The best time of each of each pair's two timers, alternating so all see the same machine."""
    best = {name: [float("inf"), float("inf")] for name in pairs}
    for _ in range(repeats):
        for name, timers in pairs.items():
            for k, timed in enumerate(timers):
                best[name][k] = min(best[name][k], timed())
    return best


def _difference(a, b):
    """max |a - b| / max |b| over matching arrays."""
    import numpy as np

    return max(float(np.max(np.abs(x - y)) / max(np.max(np.abs(y)), 1e-300))
               for x, y in zip(map(np.asarray, a), map(np.asarray, b)))


def _against_purpose_built(fluid_scene, solid_scene, n_fluid_steps, n_solid_steps, repeats, label):
    """``purpose_built`` rows: the builder's run (``jaxfsi.rollout``) of each scene against
    the purpose-built one, from the same state."""
    import importlib

    import jax

    import jaxfsi
    from jaxfsi.nmm import run as nmm_run

    sim = importlib.import_module("jaxfsi.simulate")
    fluid0 = jax.jit(sim.initial_state)(fluid_scene, fluid_scene.params)
    solid0 = jax.jit(nmm_run.initial_state)(solid_scene, solid_scene.params)
    cases = {f"dam break {label} (fluid only)": (fluid_scene, fluid0, n_fluid_steps,
                                                 purpose_built.fluid_rollout,
                                                 lambda s: (s.fluid.x, s.fluid.v, s.fluid.rho)),
             "dynamic cantilever (solid only)": (solid_scene, solid0, n_solid_steps,
                                                 purpose_built.solid_rollout,
                                                 lambda s: (s.solid.u, s.solid.v, s.solid.a))}
    pairs, differences, steps = {}, {}, {}
    for name, (scene, state, n, purpose, fields) in cases.items():
        def builder(s, scene=scene, n=n):
            return jaxfsi.rollout(scene, None, n, s)

        by_hand = purpose(scene, n)
        differences[name] = _difference(jax.jit(by_hand)(state)[0], fields(jax.jit(builder)(state)[0]))
        pairs[name], steps[name] = (_timer(builder, state), _timer(by_hand, state)), n
    return [{"scene": name, "builder_step_s": b / steps[name], "purpose_built_step_s": p / steps[name],
             "ratio": b / p, "max_difference": differences[name]}
            for name, (b, p) in _best(pairs, repeats).items()]


def _dam_break_with_a_block(dx):
    """The dam break with a 0.2 m NMM block held 1.4 m up (the water never reaches it)."""
    import jaxfsi
    from jaxfsi.nmm import cover, dynamics, elastic
    from jaxfsi.nmm import run as nmm_run

    plain = jaxfsi.scenes.dam_break(dx=dx)
    x0, y0, size = 2.8, 1.4, 0.2
    mesh = cover.structured_mesh((x0, y0), (x0 + size, y0 + size), 0.1)
    body = cover.build_cover(mesh, jaxfsi.rectangle(x0, y0, x0 + size, y0 + size))
    fixed = np.zeros((body.n_patches, 2), bool)
    fixed[nmm_run.patches_on(body, (x0, y0), (x0 + size, y0))] = True
    block = nmm_run.make_solid_scene(
        "block", cover=body, model=elastic.SolidModel(order=0, plane="strain"),
        material=elastic.Material(E=3e10, nu=0.2, rho=2400.0, gravity=(0.0, -9.81)), fixed=fixed,
        scheme=dynamics.dissipative(0.6), dt=plain.dt, t_end=plain.t_end)
    S = plain.structure
    H, L, tank_length, tank_height = 0.6, 1.2, 3.22, 1.8
    ring = np.array([[x0, y0], [x0, y0 + size], [x0 + size, y0 + size], [x0 + size, y0], [x0, y0]])
    return jaxfsi.make_scene(
        "dam-break+block", dx=dx, fluid=[jaxfsi.rectangle(0.0, 0.0, L, H)],
        walls=[np.array([[0.0, tank_height], [0.0, 0.0], [tank_length, 0.0], [tank_length, tank_height]])],
        lower=S.lower, upper=S.upper, params=plain.params,
        initial_pressure=lambda x: 1000.0 * 9.81 * (H - x[:, 1]),
        v_ref=2.0 * (9.81 * H) ** 0.5, t_end=plain.t_end, dt=plain.dt, kernel=S.kernel,
        h_factor=S.h / S.dx, shepard_every=S.shepard_every, delta_sph=S.delta_sph,
        wall_model=S.walls, load_model="pressure" if S.walls.surface else "reaction", solid=block,
        wetted=[ring])  # the plain scene's wall model


def _cantilever_in_a_puddle():
    """The dynamic cantilever and the same beam beside a puddle of 4 particles, 1 m above it."""
    import jaxfsi

    beam = jaxfsi.scenes.cantilever(mesh_size=0.05, dynamic=True)
    nodes = beam.cover.mesh.nodes
    lo, hi = nodes.min(axis=0), nodes.max(axis=0)
    dx = 0.05
    puddle = jaxfsi.rectangle(lo[0], hi[1] + 1.0, lo[0] + 2 * dx, hi[1] + 1.0 + 2 * dx)
    top = np.array([[hi[0], hi[1]], [lo[0], hi[1]]])  # the beam's top face (the fluid's side above it)
    coupled = jaxfsi.make_scene(
        "cantilever+puddle", dx=dx, fluid=[puddle], lower=(lo[0] - 0.5, lo[1] - 0.5),
        upper=(hi[0] + 0.5, hi[1] + 1.5), params=jaxfsi.Params(gravity=(0.0, 0.0)), v_ref=1.0,
        t_end=beam.t_end,
        dt=beam.dt, force_dt=True, wall_model=jaxfsi.VirtualParticles(hydrostatic=False), solid=beam,
        wetted=[top])
    return beam, coupled


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="H/25, 200 steps, 2 repeats")
    args = parser.parse_args()
    per_h, n_steps, repeats = (25, 200, 2) if args.quick else (50, 1000, 3)
    import jax

    jax.config.update("jax_enable_x64", True)  # the cantilever's first-order covers need it
    import jaxfsi
    from jaxfsi.nmm import run as nmm_run

    beam, beam_coupled = _cantilever_in_a_puddle()
    dam_break = jaxfsi.scenes.dam_break(dx=0.6 / per_h)
    solid0 = jax.jit(nmm_run.initial_state)(beam, beam.params)
    pairs = {
        f"dam break H/{per_h} (fluid only)": (_runner(dam_break, n_steps)[0],
                                              _runner(_dam_break_with_a_block(0.6 / per_h), n_steps)[0]),
        "cantilever (solid only)": (_timer(lambda s: jaxfsi.rollout(beam, None, n_steps, s)[0], solid0),
                                    _runner(beam_coupled, n_steps)[0]),
    }
    rows = [{"scene": name, "pruned_step_s": p / n_steps, "general_step_s": g / n_steps, "ratio": g / p}
            for name, (p, g) in _best(pairs, repeats).items()]
    # the solid's steps are 100x cheaper: 10x as many, and more repeats, for as steady a figure
    purpose = _against_purpose_built(dam_break, beam, n_steps, 10 * n_steps, 3 * repeats, f"H/{per_h}")
    result = {"benchmark": "pruning", **_results.provenance(), "quick": args.quick,
              "precision": "float64" if jax.config.jax_enable_x64 else "float32", "n_steps": n_steps,
              "rows": rows, "purpose_built": purpose, "bound": 1.05}
    stamp = (f"{result['date']}, {result['machine']}, jax {result['jax_version']}, {result['precision']}"
             + (" (--quick)" if args.quick else ""))
    lines = ["# What a step pays for", "", stamp, "",
             "The general step builder against a step written out by hand for the scene alone "
             "(`benchmarks/purpose_built.py`; the issue's bound: within 5 %):", "",
             "| scene | builder step [ms] | purpose-built step [ms] | ratio | runs agree to |",
             "|---|---|---|---|---|"]
    lines += [f"| {r['scene']} | {1e3 * r['builder_step_s']:.3f} | {1e3 * r['purpose_built_step_s']:.3f} | "
              f"{r['ratio']:.3f} | {r['max_difference']:.1e} |" for r in purpose]
    lines += ["", "A step as the builder prunes it against the same physics with the unused part forced on "
              "(inert): what pruning saves:", "",
              "| scene | pruned step [ms] | general step [ms] | ratio |", "|---|---|---|---|"]
    lines += [f"| {r['scene']} | {1e3 * r['pruned_step_s']:.3f} | {1e3 * r['general_step_s']:.3f} | "
              f"{r['ratio']:.2f} |" for r in rows]
    lines += ["", f"Best of alternating repeats in one process: {repeats} of {n_steps} steps (the cantilever "
              f"against its purpose-built step: {3 * repeats} of {10 * n_steps}). General: the dam break "
              "with an NMM block held above the water; the cantilever beside a puddle of four particles. The "
              "purpose-built fluid step leaves out the builder's guards (domain, density bounds, movement, "
              "finite values) and run status; the solid's its Newton loop and the hooks for cracks, fluid "
              "loads, added mass and time-varying loads. Float64 (the cantilever's first-order covers need "
              "it)."]
    _results.save("pruning", result, lines)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
