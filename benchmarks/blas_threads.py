"""The elastic gate's coupled step on one BLAS thread (jaxfsi's setting) against the BLAS
library's own count (one a core), on a quiet machine and beside another job (a busy
process on a core), each in its own process, in turn. Writes
``benchmarks/results/blas_threads.{json,md}`` (rows ``threads``, ``neighbour``,
``step_s``; ``slowdown``: beside the job over quiet, per thread setting).

    python benchmarks/blas_threads.py            # dx 2.5 mm (the scene's default), 3 repeats
    python benchmarks/blas_threads.py --quick    # dx 5 mm, 2 repeats
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time

import _results

#: JAXFSI_BLAS_THREADS for each setting: 1 thread (the default), 0 (the library's own)
SETTINGS = {"1 (jaxfsi)": "1", "library's own": "0"}
STEPS = 40


def worker(dx):
    import jax

    import jaxfsi
    from jaxfsi import driver

    scene = jaxfsi.scenes.elastic_gate(dx=dx)
    run, compile_s, state0, _ = driver.compiled(scene, scene.params, STEPS)
    best = float("inf")
    for _ in range(2):
        t0 = time.perf_counter()
        jax.block_until_ready(run(state0))
        best = min(best, time.perf_counter() - t0)
    print(json.dumps({"step_s": best / STEPS, "compile_s": compile_s, "blas": jaxfsi.blas.counts(),
                      "n_fluid": scene.n_fluid, "n_patches": scene.solid.n_patches}), flush=True)
    return 0


def measure(dx, threads, busy, cache):
    """One worker's reading, with a busy process on a core if ``busy``."""
    job = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy else None
    try:
        env = {"JAXFSI_BLAS_THREADS": threads, "JAX_COMPILATION_CACHE_DIR": cache, "JAX_ENABLE_X64": "1"}
        rows, why = _results.json_lines([sys.executable, __file__, "--worker", str(dx)], timeout=900, env=env)
    finally:
        if job is not None:
            job.kill()
            job.wait()
    if why is not None:
        raise RuntimeError(f"the worker failed: {why}")
    return rows[0]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="dx 5 mm, 2 repeats")
    parser.add_argument("--worker", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker is not None:
        return worker(args.worker)
    dx, repeats = (0.005, 2) if args.quick else (0.0025, 3)
    cache = tempfile.mkdtemp(prefix="jaxfsi-blas-cache-")
    cases = {(name, busy): (threads, busy) for name, threads in SETTINGS.items() for busy in (False, True)}
    readings = _results.interleaved({key: (lambda t=t, b=b: measure(dx, t, b, cache))
                                     for key, (t, b) in cases.items()}, repeats)
    rows = []
    for (name, busy), got in readings.items():
        best = min(got, key=lambda r: r["step_s"])
        rows.append({"threads": name, "neighbour": "a busy process" if busy else "quiet",
                     "step_s": best["step_s"], "blas": best["blas"], "n_fluid": best["n_fluid"],
                     "n_patches": best["n_patches"]})
    step = {(r["threads"], r["neighbour"]): r["step_s"] for r in rows}
    slowdown = {name: step[name, "a busy process"] / step[name, "quiet"] for name in SETTINGS}
    result = {"benchmark": "blas_threads", **_results.provenance(), "precision": "float64",
              "quick": args.quick, "case": f"elastic gate, dx {dx} m", "steps": STEPS, "repeats": repeats,
              "rows": rows, "slowdown": slowdown}
    lines = ["# The gate's step and the BLAS threads", "",
             f"{result['date']}, {result['machine']}, jax {result['jax_version']}, float64"
             + (" (--quick)" if args.quick else ""), "",
             f"The elastic gate (dx {dx} m, {rows[0]['n_fluid']} fluid particles, {rows[0]['n_patches']} "
             f"solid patches), best of {repeats} runs of {STEPS} steps in a fresh process each, the "
             "settings in turn:", "",
             "| BLAS threads | beside | step [ms] | slower than quiet |", "|---|---|---|---|"]
    for r in rows:
        ratio = r["step_s"] / step[r["threads"], "quiet"]
        lines.append(f"| {r['threads']} | {r['neighbour']} | {1e3 * r['step_s']:.2f} | {ratio:.2f}x |")
    _results.save("blas_threads", result, lines, show=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
