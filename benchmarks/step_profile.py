"""The fluid step's cost, part by part, against this machine's limits.

The peers' dam break (the Martin & Moyce column of ``peers/peers.py``: Wendland C2 at
h = 1.3 dx, alpha = 0.1) at 5k and 20k fluid particles, float64, from a state in the
middle of its run (t = 0.4 s: the surge on the floor, the list rebuilt every few steps).
Each part of a step is compiled on its own and timed on that state (the median of
repeats, the parts called in turn): the neighbour build and the check that decides it,
the wall pressure (the wall model's interpolation), the rates (the fluid and wall pair
passes, eqs. 5-6), the keep-out and guards, the Shepard filter; then whole steps (a
compiled chunk, its rebuilds and records included). Beside each: XLA's own count of the
flops and bytes of the part's compiled program (``cost_analysis``), the elements its
gathers fetch (from its HLO), and the time its flops and its gathers take at the
machine's measured limits, so each part reads as how far it sits from what this machine
could do:

- memory bandwidth: a streaming ``a + s b`` over arrays far larger than the caches (for
  reference: a step's arrays stay in the caches, so it bounds no part);
- arithmetic: eight independent chains of fused multiply-adds over a cache-resident
  array (the peak for elementwise code, on every core);
- gathers: ``a[idx]`` of a particle field at neighbour-like indices, elements a second
  (XLA's CPU gathers are a scalar loop, so a pair pass that gathers is bound by this
  rate before either of the others).

Writes ``benchmarks/results/step_profile.{json,md}``.

    python benchmarks/step_profile.py           # 5k and 20k particles (about 8 min)
    python benchmarks/step_profile.py --quick   # 1.3k particles (about a minute)
"""

import argparse
import math
import re
import sys
import time

import _results
import jax
import jax.numpy as jnp
import numpy as np

import jaxfsi
from jaxfsi import driver
from jaxfsi.sph import eos, fluid, neighbors, walls
from jaxfsi.sph import step as sph_step

G, H, A, TANK = 9.81, 2.0, 1.0, 4.0
C0 = 10.0 * math.sqrt(2 * G * H)
T_STATE = 0.4  # [s] the state the parts are timed on


GATHER = re.compile(r"= \w+\[([\d,]*)\]\S* gather\(")


def timer(f, *args):
    """A callable timing one call of the compiled ``f(*args)`` [s], and the compiled
    program's cost: XLA's flops and bytes, and the elements its gathers fetch (from its HLO)."""
    compiled = jax.jit(f).lower(*args).compile()
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    shapes = (m.group(1).split(",") for m in GATHER.finditer(compiled.as_text()))
    gathered = sum(math.prod(int(d) for d in dims if d) for dims in shapes)
    jax.block_until_ready(compiled(*args))

    def timed():
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        return time.perf_counter() - t0

    return timed, {"flops": float(cost.get("flops", 0.0)), "bytes": float(cost.get("bytes accessed", 0.0)),
                   "gathered": gathered}


def machine_limits(repeats):
    """Measured: streaming bandwidth [B/s] from memory (arrays far past the caches), fused
    multiply-adds [flop/s] (eight independent chains, cache resident) and the rate of a
    gather at neighbour-like indices [elements/s] (a 5k-particle row of 28 slots)."""
    rng = np.random.default_rng(0)
    rows, k, n = 5000, 28, 1 << 23  # 64 MiB a float64 array
    timers = {"memory": timer(lambda a, b: a + 1.5 * b, jnp.ones(n), jnp.full(n, 0.5))[0]}

    def chains(x):
        ys = [x * (1.0 + 1e-3 * c) for c in range(8)]
        for _ in range(16):
            ys = [y * 0.999 + 0.001 for y in ys]
        return sum(ys)

    small = jnp.ones(1 << 16)  # 512 KiB: cache resident
    timers["fma"], _ = timer(chains, small)
    near = (np.arange(rows)[:, None] + rng.integers(-150, 150, (rows, k))) % rows  # a few lattice rows away
    timers["gather"], _ = timer(lambda f, i: f[i], jnp.asarray(rng.random(rows)),
                                jnp.asarray(near, dtype=jnp.int32))
    t = {name: float(np.median(v)) for name, v in _results.interleaved(timers, repeats).items()}
    return {"memory_bandwidth_B_per_s": 3 * 8 * n / t["memory"],
            "flops_per_s": (8 + 8 * 16 * 2) * small.size / t["fma"], "gathers_per_s": rows * k / t["gather"]}


def mid_run_state(dx):
    """The peers' dam break at ``dx`` [m] and its state at :data:`T_STATE`."""
    scene = jaxfsi.scenes.dam_break(H=H, L=A, tank_length=TANK, tank_height=TANK, dx=dx, c0=C0, t_end=0.8,
                                    alpha=0.1, kernel="wendland", h_factor=1.3)
    chunk = 200
    run, _, state, _ = driver.compiled(scene, None, chunk)
    for _ in range(int(round(T_STATE / scene.dt / chunk))):
        state = run(state)[0]
    driver.check(scene, state)
    return scene, run, chunk, state


def parts(scene, state):
    """``{part: (f, args)}``: each part of a step, a function of arrays, at ``state``."""
    S, params, f = scene.fluid.structure, scene.params, state.fluid
    volume, wall, nf = scene.fluid.volume, state.wall, S.n_fluid
    x_all = jnp.concatenate([f.x, wall.x])
    active_all = jnp.concatenate([f.active, wall.size > 0])
    nbr = f.neighbors

    def build(x, active):
        return neighbors.build(S.spec, x, active, nf, nbr).idx

    def check(x, active):  # the update's test alone: has a particle moved half the skin?
        moved2 = jnp.sum((x - nbr.x_ref) ** 2, axis=1)
        return jnp.max(jnp.where(active, moved2, 0.0)) > (0.5 * S.spec.skin) ** 2

    idx_f, idx_w, wet = sph_step.wet_rows(S, nbr, wall)  # what the step's passes evaluate

    def wall_pressure(x, rho):
        p = eos.pressure(rho, params.rho0, params.c0)
        return S.walls.pressure(S.kernel, S.h, params, wet, x, p, rho, f.active, idx_w, acceleration=wet.a)

    def rates(x, v, rho):
        P = sph_step.particles(S, params, x, v, rho, f.active, volume, wet, idx_w)
        out = fluid.rates(S.kernel, S.h, params, P, idx_f, idx_w, delta_sph=S.delta_sph,
                          artificial_viscosity=S.artificial_viscosity, laminar_viscosity=S.laminar_viscosity,
                          surface_walls=S.walls.surface, spacing=S.dx, reactions=S.reactions)
        return out.dv, out.drho

    def keep_out_and_guard(x, v, rho):
        s, row = walls.crossing(x, wall, nbr.idx[nf:], nf, S.dx)
        x, v, _ = walls.keep_out(x, v, wall, s, row, 1e-3 * S.dx)
        new, status = sph_step.guard(S, params, f, f._replace(x=x, v=v, rho=rho), state.status, state.step)
        return new.x, new.v, new.rho, status.excluded

    def shepard(x, v, rho):
        P = sph_step.particles(S, params, x, v, rho, f.active, volume, None, None)
        return fluid.shepard_density(S.kernel, S.h, P, jnp.minimum(nbr.idx[:nf], nf))

    fields = (f.x, f.v, f.rho)
    return {"neighbour build": (build, (x_all, active_all)), "rebuild check": (check, (x_all, active_all)),
            "wall pressure": (wall_pressure, (f.x, f.rho)), "rates (pair passes)": (rates, fields),
            "keep-out and guards": (keep_out_and_guard, fields), "Shepard": (shepard, fields)}


def profile(dx, limits, repeats):
    scene, run, chunk, state = mid_run_state(dx)
    S = scene.fluid.structure
    timers, costs = {}, {}
    for name, (f, args) in parts(scene, state).items():
        timers[name], costs[name] = timer(f, *args)

    def steps():
        t0 = time.perf_counter()
        jax.block_until_ready(run(state))
        return (time.perf_counter() - t0) / chunk

    timers["whole step"] = steps
    readings = _results.interleaved(timers, repeats)
    after = run(state)[0]
    builds = int(after.fluid.neighbors.n_builds - state.fluid.neighbors.n_builds)
    rows = []
    for name, times in readings.items():
        t = float(np.median(times))
        row = {"part": name, "ms": 1e3 * t}
        if name in costs:
            c = costs[name]
            each = {"arithmetic": c["flops"] / limits["flops_per_s"],
                    "gathers": c["gathered"] / limits["gathers_per_s"]}
            bound = max(each, key=each.get)
            row.update(flops=c["flops"], bytes=c["bytes"], gathered=c["gathered"],
                       gflops_per_s=c["flops"] / t / 1e9, gbytes_per_s=c["bytes"] / t / 1e9,
                       limits_ms={k: 1e3 * v for k, v in each.items()}, bound=bound,
                       limit_ms=1e3 * each[bound], over_limit=t / each[bound])
        rows.append(row)
    slots = S.spec.max_neighbors * (S.n_fluid + 2 * S.spec.wet_capacity)
    return {"dx": dx, "n_fluid": S.n_fluid, "n_wall": S.n_wall, "wet_capacity": S.spec.wet_capacity,
            "max_neighbors": S.spec.max_neighbors,
            "t_state_s": float(state.t), "builds_per_step": builds / chunk, "pair_slots_per_step": slots,
            "parts": rows}


def markdown(result):
    lim = result["limits"]
    lines = ["# The fluid step, part by part, against the machine's limits", "",
             f"{result['date']}, {result['machine']}, jax {result['jax_version']}, float64; the peers' dam "
             "break (Martin & Moyce column, Wendland C2 at h = 1.3 dx) at its state at t = "
             f"{T_STATE} s. Measured limits: streaming from memory "
             f"{lim['memory_bandwidth_B_per_s'] / 1e9:.1f} GB/s, fused multiply-adds "
             f"{lim['flops_per_s'] / 1e9:.1f} GFLOP/s, gathers at neighbour-like "
             f"indices {lim['gathers_per_s'] / 1e6:.0f} M elements/s.", "",
             "flops, bytes: XLA's count for the part's compiled program; gathered: the elements its gathers "
             "fetch (its HLO); limit: the larger of flops / peak and gathered / gather rate, and which it is "
             "(the bytes XLA counts are mostly its fusions' reads of arrays that stay in the caches, so the "
             "GB/s column may pass the memory's: not a bound); x limit: the part's time over it. Whole step: "
             "a compiled chunk's time a "
             "step (rebuilds as they fall, records included).", ""]
    for case in result["cases"]:
        c = case
        lines += [f"## {c['n_fluid']} fluid particles, {c['n_wall']} wall particles (dx {c['dx']} m)", "",
                  f"{c['max_neighbors']} neighbour slots a row; {c['wet_capacity']} wet wall rows evaluated; "
                  f"{c['pair_slots_per_step']} slots a step (the wet rows' twice); "
                  f"{c['builds_per_step']:.3f} builds a step.", "",
                  "| part | ms | MFLOP | MB | M gathered | GFLOP/s | GB/s | limit [ms] (bound) | x limit |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in case["parts"]:
            if "flops" in r:
                lines.append(f"| {r['part']} | {r['ms']:.3f} | {r['flops'] / 1e6:.2f} | "
                             f"{r['bytes'] / 1e6:.2f} | {r['gathered'] / 1e6:.2f} | "
                             f"{r['gflops_per_s']:.2f} | {r['gbytes_per_s']:.2f} | "
                             f"{r['limit_ms']:.3f} ({r['bound']}) | "
                             f"{r['over_limit']:.1f} |")
            else:
                lines.append(f"| {r['part']} | {r['ms']:.3f} | | | | | | | |")
        lines.append("")
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1.3k particles, fewer repeats")
    parser.add_argument("--out", default=_results.RESULTS, help="results folder")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)  # before any array is made
    repeats = 5 if args.quick else 15
    limits = machine_limits(repeats)
    cases = [profile(dx, limits, repeats) for dx in ((0.04,) if args.quick else (0.02, 0.01))]
    result = {"benchmark": "step_profile", **_results.provenance(), "quick": args.quick, "limits": limits,
              "cases": cases}
    _results.save("step_profile", result, markdown(result), directory=args.out, show=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
