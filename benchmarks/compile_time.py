"""Compile time of every built-in scene's step: each scene at its defaults in a fresh
process (no persistent cache), float64 (what the scenes with linear covers and Koyna
need; the same for all), the time to build the scene, to compile its start (the run's
constants and initial state) and to compile its chunk of steps. Writes
``benchmarks/results/compile_time.{json,md}`` (rows ``scene``, ``n_fluid``, ``n_patches``,
``chunk``, ``build_s``, ``start_s``, ``compile_s``; the bound: 10 s a step).

    python benchmarks/compile_time.py            # every scene
    python benchmarks/compile_time.py --quick    # the dam break and the cantilever
"""

import argparse
import json
import sys
import time
from pathlib import Path

import _results

#: the compile time a scene's step should stay under on this machine [s]
BOUND_S = 10.0


def worker(name):
    import jax

    jax.config.update("jax_enable_x64", True)
    import jaxfsi
    from jaxfsi import driver, step
    from jaxfsi import params as params_mod

    t0 = time.perf_counter()
    scene = jaxfsi.scenes.REGISTRY[name]()
    scene, _, chunk = driver.steps(scene)
    build_s = time.perf_counter() - t0
    params = params_mod.checked(scene.params, None)
    t0 = time.perf_counter()
    constants, state = jax.block_until_ready(jax.jit(step.start)(scene, params))
    start_s = time.perf_counter() - t0
    _, compile_s = driver.compiled_chunk(scene.parts, chunk, params, constants, state)
    print(json.dumps({"scene": name, "n_fluid": scene.n_fluid,
                      "n_patches": 0 if scene.solid is None else scene.solid.n_patches, "chunk": chunk,
                      "build_s": build_s, "start_s": start_s, "compile_s": compile_s}), flush=True)
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the dam break and the cantilever only")
    parser.add_argument("--out", type=Path, default=_results.RESULTS, help="results folder")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker is not None:
        return worker(args.worker)
    import jaxfsi

    names = ["dam-break", "cantilever"] if args.quick else list(jaxfsi.scenes.REGISTRY)
    rows = []
    for name in names:
        got, why = _results.json_lines([sys.executable, __file__, "--worker", name], timeout=900,
                                       env={"JAX_ENABLE_COMPILATION_CACHE": "false"})
        rows.append(got[0] if got else {"scene": name, "failed": why})
        print(name, rows[-1].get("compile_s", why), file=sys.stderr, flush=True)
    result = {"benchmark": "compile_time", **_results.provenance(), "precision": "float64",
              "quick": args.quick, "bound_s": BOUND_S, "rows": rows}
    lines = ["# Compile time of each scene's step", "",
             f"{result['date']}, {result['machine']}, jax {result['jax_version']}, float64"
             + (" (--quick)" if args.quick else ""), "",
             "Each scene at its defaults in a fresh process, no persistent cache:", "",
             "| scene | fluid particles | solid patches | steps a chunk | build [s] | start [s] | "
             f"step chunk [s] | under {BOUND_S:g} s |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "failed" in r:
            lines.append(f"| {r['scene']} | failed: {r['failed']} |  |  |  |  |  |  |")
            continue
        under = "yes" if r["compile_s"] < BOUND_S else "no"
        lines.append(f"| {r['scene']} | {r['n_fluid']} | {r['n_patches']} | {r['chunk']} | "
                     f"{r['build_s']:.1f} | {r['start_s']:.1f} | {r['compile_s']:.1f} | {under} |")
    _results.save("compile_time", result, lines, directory=args.out, show=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
