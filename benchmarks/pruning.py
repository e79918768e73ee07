"""What a step pays for, timed side by side in one process (alternating
repeats: the best of each, and the median of their ratios). Writes ``benchmarks/results/pruning.{json,md}``:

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

    python benchmarks/pruning.py           # dam break H/50 (float64), about 6 min
    python benchmarks/pruning.py --quick   # H/25, fewer and shorter repeats
"""

import time

import _results
import numpy as np
import purpose_built
from coupled_step import _runner  # a compiled chunk of fluid/coupled steps and its timer

import jaxfsi
from jaxfsi.nmm.model import SolidModel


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


def _compared(times, n_steps):
    """``(first's best step [s], second's best step [s], ratio of the bests, median of the
    repeats' ratios)``: the best is the least disturbed; the median says how steady the ratio is."""
    first, second = np.asarray(times[0]), np.asarray(times[1])
    return (first.min() / n_steps, second.min() / n_steps, float(first.min() / second.min()),
            float(np.median(first / second)))


def _difference(a, b):
    """max |a - b| / max |b| over matching arrays."""
    import numpy as np

    return max(float(np.max(np.abs(x - y)) / max(np.max(np.abs(y)), 1e-300))
               for x, y in zip(map(np.asarray, a), map(np.asarray, b)))


def _against_purpose_built(fluid, solid, label):
    """``purpose_built`` rows: the builder's run (``jaxfsi.rollout`` as ``simulate`` runs it:
    one scan of its step, no checkpoints) of each scene against the purpose-built one, from
    the same state; ``fluid``, ``solid``: ``(scene, steps a
    run, repeats)``."""
    import jax

    fluid_scene, n = fluid[:2]
    cases = {f"dam break {label} (fluid only)": (*fluid, purpose_built.fluid_rollout,
                                                 lambda s: (s.fluid.x, s.fluid.v, s.fluid.rho),
                                                 purpose_built.fluid_rollout(fluid_scene, n, guards=False)),
             "dynamic cantilever (solid only)": (*solid, purpose_built.solid_rollout,
                                                 lambda s: tuple(s.solid.motion[:3]), None)}
    rows = []
    for name, (scene, n, repeats, purpose, fields, unguarded) in cases.items():
        state = jax.jit(jaxfsi.initial_state)(scene, scene.params)

        def builder(s, scene=scene, n=n):
            return jaxfsi.rollout(scene, None, n, s, checkpoint=False)

        by_hand = purpose(scene, n)
        difference = _difference(jax.jit(by_hand)(state)[0], fields(jax.jit(builder)(state)[0]))
        timers = {"builder": _timer(builder, state), "by hand": _timer(by_hand, state)}
        if unguarded is not None:
            timers["unguarded"] = _timer(unguarded, state)
        times = _results.interleaved(timers, repeats)
        b, p, ratio, median = _compared((times["builder"], times["by hand"]), n)
        rows.append({"scene": name, "builder_step_s": b, "purpose_built_step_s": p, "ratio": ratio,
                     "median_ratio": median, "n_steps": n, "repeats": repeats, "max_difference": difference,
                     "unguarded_step_s": None if unguarded is None else min(times["unguarded"]) / n})
    return rows


def _dam_break_with_a_block(dx):
    """The dam break with a 0.2 m NMM block held 1.4 m up (the water never reaches it)."""
    from jaxfsi.nmm import cover, dynamics, elastic
    from jaxfsi.nmm import scene as nmm_scene

    plain = jaxfsi.scenes.dam_break(dx=dx)
    x0, y0, size = 2.8, 1.4, 0.2
    mesh = cover.structured_mesh((x0, y0), (x0 + size, y0 + size), 0.1)
    body = cover.build_cover(mesh, jaxfsi.rectangle(x0, y0, x0 + size, y0 + size))
    fixed = np.zeros((body.n_patches, 2), bool)
    fixed[nmm_scene.patches_on(body, (x0, y0), (x0 + size, y0))] = True
    block = jaxfsi.make_solid_scene(
        "block", cover=body, model=SolidModel(order=0, plane="strain"),
        material=elastic.Material(E=3e10, nu=0.2, rho=2400.0, gravity=(0.0, -9.81)), fixed=fixed,
        scheme=dynamics.dissipative(0.6), dt=plain.dt, t_end=plain.t_end)
    S = plain.fluid.structure
    H, L, tank_length, tank_height = 0.6, 1.2, 3.22, 1.8
    ring = np.array([[x0, y0], [x0, y0 + size], [x0 + size, y0 + size], [x0 + size, y0], [x0, y0]])
    return jaxfsi.make_scene(
        "dam-break+block", dx=dx, fluid=[jaxfsi.rectangle(0.0, 0.0, L, H)],
        walls=[np.array([[0.0, tank_height], [0.0, 0.0], [tank_length, 0.0], [tank_length, tank_height]])],
        lower=S.lower, upper=S.upper, params=plain.params,
        initial_pressure=lambda x: 1000.0 * 9.81 * (H - x[:, 1]),
        v_ref=2.0 * (9.81 * H) ** 0.5, t_end=plain.t_end, dt=plain.dt,
        sph=jaxfsi.SPHOptions(S.kernel, h_factor=S.h / S.dx, wall_model=S.walls,
                              shepard_every=S.shepard_every, delta_sph=S.delta_sph),  # the plain scene's
        interface=jaxfsi.InterfaceOptions("pressure" if S.walls.surface else "reaction"), solid=block,
        wetted=[ring])


def _cantilever_in_a_puddle():
    """The dynamic cantilever and the same beam beside a puddle of 4 particles, 1 m above it."""

    beam = jaxfsi.scenes.cantilever(mesh_size=0.05, dynamic=True)
    nodes = beam.solid.cover.mesh.nodes
    lo, hi = nodes.min(axis=0), nodes.max(axis=0)
    dx = 0.05
    puddle = jaxfsi.rectangle(lo[0], hi[1] + 1.0, lo[0] + 2 * dx, hi[1] + 1.0 + 2 * dx)
    top = np.array([[hi[0], hi[1]], [lo[0], hi[1]]])  # the beam's top face (the fluid's side above it)
    coupled = jaxfsi.make_scene(
        "cantilever+puddle", dx=dx, fluid=[puddle], lower=(lo[0] - 0.5, lo[1] - 0.5),
        upper=(hi[0] + 0.5, hi[1] + 1.5), params=jaxfsi.Params(gravity=(0.0, 0.0)), v_ref=1.0,
        t_end=beam.t_end,
        dt=beam.dt, force_dt=True,
        sph=jaxfsi.SPHOptions(wall_model=jaxfsi.VirtualParticles(hydrostatic=False)),
        solid=beam,
        wetted=[top])
    return beam, coupled


def main():
    quick, per_h, n_steps, repeats = _results.dam_break_steps(__doc__.splitlines()[0])
    import jax

    jax.config.update("jax_enable_x64", True)  # the cantilever's first-order covers need it

    beam, beam_coupled = _cantilever_in_a_puddle()
    dam_break = jaxfsi.scenes.dam_break(dx=0.6 / per_h)
    solid0 = jax.jit(jaxfsi.initial_state)(beam, beam.params)
    pairs = {
        f"dam break H/{per_h} (fluid only)": (_runner(dam_break, n_steps)[0],
                                              _runner(_dam_break_with_a_block(0.6 / per_h), n_steps)[0]),
        "cantilever (solid only)": (_timer(lambda s: jaxfsi.rollout(beam, None, n_steps, s,
                                                                    checkpoint=False)[0], solid0),
                                    _runner(beam_coupled, n_steps)[0]),
    }
    times = _results.interleaved({(name, k): timed for name, pair in pairs.items()
                                  for k, timed in enumerate(pair)}, repeats)
    rows = []
    for name in pairs:
        p, g, ratio, median = _compared((times[name, 0], times[name, 1]), n_steps)
        rows.append({"scene": name, "pruned_step_s": p, "general_step_s": g, "ratio": 1.0 / ratio,
                     "median_ratio": 1.0 / median})
    # many short alternating runs (the machine's noise is a few %); the solid's steps are 100x cheaper
    purpose = _against_purpose_built((dam_break, n_steps // 3, 4 * repeats - 2),
                                     (beam, 10 * n_steps, 4 * repeats), f"H/{per_h}")
    result = {"benchmark": "pruning", **_results.provenance(), "quick": quick,
              "precision": "float64" if jax.config.jax_enable_x64 else "float32", "n_steps": n_steps,
              "rows": rows, "purpose_built": purpose, "bound": 1.05}
    stamp = (f"{result['date']}, {result['machine']}, jax {result['jax_version']}, {result['precision']}"
             + (" (--quick)" if quick else ""))
    lines = ["# What a step pays for", "", stamp, "",
             "The general step builder against a step written out by hand for the scene alone "
             "(`benchmarks/purpose_built.py`; the issue's bound: within 5 %):", "",
             "| scene | builder step [ms] | purpose-built step [ms] | ratio | median ratio | repeats x steps "
             "| runs agree to |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['scene']} | {1e3 * r['builder_step_s']:.3f} | {1e3 * r['purpose_built_step_s']:.3f} | "
              f"{r['ratio']:.3f} | {r['median_ratio']:.3f} | {r['repeats']} x {r['n_steps']} | "
              f"{r['max_difference']:.1e} |" for r in purpose]
    lines += [f"\nWithout its guards (every particle active throughout: a mask the compiler folds away) the "
              f"purpose-built {r['scene']} step takes {1e3 * r['unguarded_step_s']:.3f} ms: the guards are "
              f"{100 * (1 - r['unguarded_step_s'] / r['purpose_built_step_s']):.0f} % of the guarded step."
              for r in purpose if r["unguarded_step_s"] is not None]
    lines += ["", "A step as the builder prunes it against the same physics with the unused part forced on "
              "(inert): what pruning saves:", "",
              "| scene | pruned step [ms] | general step [ms] | ratio | median ratio |",
              "|---|---|---|---|---|"]
    lines += [f"| {r['scene']} | {1e3 * r['pruned_step_s']:.3f} | {1e3 * r['general_step_s']:.3f} | "
              f"{r['ratio']:.2f} | {r['median_ratio']:.2f} |" for r in rows]
    lines += ["", f"Alternating repeats in one process (here {repeats} of {n_steps} steps): the ratio of "
              "the best times (the least disturbed) and the median of the repeats' ratios. General: the "
              "dam break with an NMM block held above the water; the cantilever beside a puddle of four "
              "particles. The purpose-built fluid step keeps the guards every fluid run needs (domain, "
              "density bounds, movement, finite values) and leaves out the coupling's hooks; the solid's its "
              "Newton loop and the hooks for cracks, fluid loads, added mass and time-varying loads. Float64 "
              "(the cantilever's first-order covers need it)."]
    _results.save("pruning", result, lines, show=True)


if __name__ == "__main__":
    main()
