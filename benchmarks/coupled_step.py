"""Coupled step against rigid-wall step: the paper's dam break (5.2) with rigid walls and
with 0.1 m concrete NMM walls (``dam-break-elastic``), same resolution and dt, measured side
by side in one process (alternating repeats, best of each). Writes
``benchmarks/results/coupled_step.{json,md}`` with ``rigid_step_s``, ``coupled_step_s``
and ``ratio`` (the issue's bound: at most 1.5).

    python benchmarks/coupled_step.py           # H/50 (the main job), 1000 steps, 3 repeats
    python benchmarks/coupled_step.py --quick   # H/25, 200 steps, 2 repeats
"""

import time

import _results

import jaxfsi


def _runner(scene, n_steps):
    """A compiled chunk of ``n_steps`` steps and a function timing one call of it from the
    initial state [s]."""
    import jax

    from jaxfsi import driver

    run, compile_s, state0, _ = driver.compiled(scene, scene.params, n_steps)

    def timed():
        jax.block_until_ready(state0)
        t0 = time.perf_counter()
        state, _ = run(state0)
        jax.block_until_ready(state)
        elapsed = time.perf_counter() - t0
        driver.check(scene, state)
        return elapsed

    return timed, compile_s


def main():
    quick, per_h, n_steps, repeats = _results.dam_break_steps(__doc__.splitlines()[0])
    import jax


    scenes = {"rigid": jaxfsi.scenes.dam_break(dx=0.6 / per_h),
              "coupled": jaxfsi.scenes.dam_break_elastic(dx=0.6 / per_h)}
    runners = {name: _runner(scene, n_steps) for name, scene in scenes.items()}
    times = _results.interleaved({name: timed for name, (timed, _) in runners.items()}, repeats)
    best = {name: min(t) for name, t in times.items()}
    rigid_step_s, coupled_step_s = best["rigid"] / n_steps, best["coupled"] / n_steps
    coupled = scenes["coupled"]
    result = {
        "benchmark": "coupled_step",
        **_results.provenance(),
        "quick": quick,
        "precision": "float64" if jax.config.jax_enable_x64 else "float32",
        "case": f"dam break H/{per_h}",
        "n_fluid": coupled.n_fluid,
        "n_patches": coupled.solid.n_patches,
        "n_steps": n_steps,
        "dt_s": coupled.dt,
        "rigid_step_s": rigid_step_s,
        "coupled_step_s": coupled_step_s,
        "ratio": coupled_step_s / rigid_step_s,
        "compile_s": {name: c for name, (_, c) in runners.items()},
    }
    lines = [
        "# Coupled step against rigid-wall step: dam break, concrete NMM walls",
        "",
        f"{result['date']}, {result['machine']}, jax {result['jax_version']}, {result['precision']}"
        + (" (--quick)" if quick else ""),
        "",
        "| case | fluid particles | solid patches | steps | rigid step [ms] | coupled step [ms] | ratio |",
        "|---|---|---|---|---|---|---|",
        f"| {result['case']} | {result['n_fluid']} | {result['n_patches']} | {n_steps} | "
        f"{1e3 * rigid_step_s:.2f} | {1e3 * coupled_step_s:.2f} | {result['ratio']:.2f} |",
        "",
        f"Best of {repeats} alternating repeats of {n_steps} steps from the column at rest, one process.",
    ]
    _results.save("coupled_step", result, lines, show=True)


if __name__ == "__main__":
    main()
