"""What the parts a scene does not use would cost (issue 7, build 4): each scene's step as
the builder prunes it against the same physics with the unused part forced on but inert,
timed side by side in one process (alternating repeats, best of each). Writes
``benchmarks/results/pruning.{json,md}``, rows ``scene``, ``pruned_step_s``,
``general_step_s``, ``ratio``.

- fluid only: the dam break (rigid walls) against the same dam break with a small NMM
  block held in the air above the water (a coupled step: Newmark, CG, virtual particles
  that meet no fluid);
- solid only: the dynamic cantilever against the same cantilever in a coupled scene with
  a puddle of water far from it (a fluid step, cell list and all, on a few particles).

    python benchmarks/pruning.py           # dam break H/50, 1000 steps, 3 repeats (float64)
    python benchmarks/pruning.py --quick   # H/25, 200 steps, 2 repeats
"""

import argparse
import time

import _results
import numpy as np
from coupled_step import _runner  # a compiled chunk of fluid/coupled steps and its timer


def _solid_runner(scene, n_steps):
    """A compiled chunk of ``n_steps`` solid-only Newmark steps and a function timing it [s]."""
    import jax

    from jaxfsi.nmm import run as nmm_run

    run = jax.jit(lambda p: nmm_run.rollout(scene, p, n_steps)[0])
    jax.block_until_ready(run(scene.params))  # compiled

    def timed():
        t0 = time.perf_counter()
        jax.block_until_ready(run(scene.params))
        return time.perf_counter() - t0

    return timed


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

    beam, beam_coupled = _cantilever_in_a_puddle()
    pairs = {
        f"dam break H/{per_h} (fluid only)": (_runner(jaxfsi.scenes.dam_break(dx=0.6 / per_h), n_steps)[0],
                                              _runner(_dam_break_with_a_block(0.6 / per_h), n_steps)[0]),
        "cantilever (solid only)": (_solid_runner(beam, n_steps), _runner(beam_coupled, n_steps)[0]),
    }
    best = {name: [float("inf"), float("inf")] for name in pairs}
    for _ in range(repeats):  # alternating, so both see the same machine
        for name, runners in pairs.items():
            for k, timed in enumerate(runners):
                best[name][k] = min(best[name][k], timed())
    rows = [{"scene": name, "pruned_step_s": p / n_steps, "general_step_s": g / n_steps, "ratio": g / p}
            for name, (p, g) in best.items()]
    result = {"benchmark": "pruning", **_results.provenance(), "quick": args.quick,
              "precision": "float64" if jax.config.jax_enable_x64 else "float32", "n_steps": n_steps,
              "rows": rows}
    lines = ["# A step as pruned against the same physics with the unused part forced on (inert)", "",
             f"{result['date']}, {result['machine']}, jax {result['jax_version']}, {result['precision']}"
             + (" (--quick)" if args.quick else ""), "",
             "| scene | pruned step [ms] | general step [ms] | ratio |", "|---|---|---|---|"]
    lines += [f"| {r['scene']} | {1e3 * r['pruned_step_s']:.3f} | {1e3 * r['general_step_s']:.3f} | "
              f"{r['ratio']:.2f} |" for r in rows]
    lines += ["", f"Best of {repeats} alternating repeats of {n_steps} steps, one process. General: the dam "
              "break with an NMM block held above the water; the cantilever beside a puddle of four "
              "particles; float64 (the cantilever's first-order covers need it)."]
    _results.save("pruning", result, lines)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
