"""Fluid throughput: particle-steps per second of the dam break (paper 5.2, rigid walls).

Two resolutions (H/25 and the paper's H/50) in float32 and float64, and the H/50 case with
the neighbour list rebuilt every step (skin 0) against the default Verlet list, measured
side by side in one invocation (each precision in its own process: x64 is global to a
process). Writes ``benchmarks/results/fluid_throughput.{json,md}``.

    python benchmarks/fluid_throughput.py           # full: 2000 steps a case, 3 repeats
    python benchmarks/fluid_throughput.py --quick   # under a minute: 300 steps, 1 repeat
"""

import argparse
import json
import os
import subprocess
import sys

import _results

import jaxfsi


def measure(precision, cases, n_steps, repeats):
    """Run in a child process: one row per resolution."""
    import jax

    if precision == "float64":
        jax.config.update("jax_enable_x64", True)
    import time

    from jaxfsi import driver

    rows = []
    for per_h, skin in cases:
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
        rows.append({
            "case": f"dam-break H/{per_h}" + (", rebuild every step" if skin == 0 else ""),
            "n_particles": scene.n_fluid,
            "n_wall": scene.fluid.structure.n_wall,
            "precision": precision,
            "n_steps": 5 * chunk,
            "run_s": best,
            "compile_s": compile_s,
            "step_ms": 1e3 * best / (5 * chunk),
            "particle_steps_per_s": scene.n_fluid * 5 * chunk / best,
            "neighbor_builds": int(state.fluid.neighbors.n_builds),
            "max_neighbors": scene.fluid.structure.spec.max_neighbors,
            "kernel": type(scene.fluid.structure.kernel).__name__,
        })
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a subset, under a minute")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    n_steps, repeats = (300, 1) if args.quick else (2000, 3)
    cases = [(25, None), (50, None), (50, 0.0)]
    if args.child:
        print(json.dumps(measure(args.child, cases, n_steps, repeats)))
        return
    rows = []
    for precision in ("float32", "float64"):
        cmd = [sys.executable, __file__, "--child", precision] + (["--quick"] if args.quick else [])
        out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=os.environ)
        rows += json.loads(out.stdout.strip().splitlines()[-1])

    result = {
        "benchmark": "fluid_throughput",
        **_results.provenance(),
        "quick": args.quick,
        "precision": "float32 and float64 (per row)",
        "rows": rows,
    }
    f32 = {r["case"]: r["particle_steps_per_s"] for r in rows if r["precision"] == "float32"}
    lines = [
        "# Fluid throughput: dam break (rigid walls), particle-steps per second",
        "",
        f"{result['date']}, {result['machine']}, jax {result['jax_version']}"
        + (" (--quick)" if args.quick else ""),
        "",
        "| case | fluid particles | wall particles | precision | steps | step [ms] | "
        "particle-steps/s | vs float32 | neighbour builds | compile [s] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['n_particles']} | {r['n_wall']} | {r['precision']} | "
            f"{r['n_steps']} | {r['step_ms']:.2f} | {r['particle_steps_per_s']:.3g} | "
            f"{r['particle_steps_per_s'] / f32[r['case']]:.2f} | {r['neighbor_builds']} | "
            f"{r['compile_s']:.1f} |"
        )
    for precision in ("float32", "float64"):
        by = {r["case"]: r["particle_steps_per_s"] for r in rows if r["precision"] == precision}
        every = by.get("dam-break H/50, rebuild every step")
        if every:
            lines += ["", f"Verlet list (skin = support/4) against a rebuild every step, H/50 "
                      f"{precision}: {by['dam-break H/50'] / every:.2f}x the throughput."]
    lines += ["", "Particle-steps count fluid particles only; the steps start from the column at rest "
              "(the collapse), one process per precision."]
    _results.save("fluid_throughput", result, lines, show=True)


if __name__ == "__main__":
    main()
