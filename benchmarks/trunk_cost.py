"""What a change of the code's shape costs: the same measurements of two revisions of
jaxfsi, side by side on this machine, their worker processes alternating (these VMs are
noisy). Writes ``benchmarks/results/trunk_cost.{json,md}`` (rows ``quantity``,
``base``, ``head``, ``ratio`` = head / base of the best of the repeats).

The quantities, each through the public API both revisions share (``jaxfsi.simulate``,
``jaxfsi.rollout``; ``run_s`` excludes compilation):
- the fluid step: the dam break, H/50, float32 (its throughput is 5000 / step);
- the coupled step and its ratio to the rigid step: the dam break in elastic walls, H/50,
  float32;
- the solid step: the dynamic cantilever, linear covers, H/8, float64;
- the gradient's cost over the forward run's (jax.grad of a mean-square record through
  ``rollout``, float64), and both times, so that a faster forward run is not read as a
  dearer gradient: a fluid column, the cantilever, the hydrostatic plate.

    python benchmarks/trunk_cost.py --base c8fefe6          # 3 repeats (--repeats N)
    python benchmarks/trunk_cost.py --base c8fefe6 --quick  # 1 repeat, fewer steps
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _results

ROOT = Path(__file__).resolve().parent.parent


def _record(records, name):
    """A record by name from ``rollout``'s records, whichever revision made them: a dict of
    them (a fluid or coupled run before the trunk was rebuilt), a solid run's named fields
    (then), or the composed step's :class:`jaxfsi.step.Record` (now)."""
    if isinstance(records, dict):
        return records[name]
    if name == "solid_probes":
        return records.solid.probes if hasattr(records, "solid") else records.probes
    return records.observers[name]


def _run_s(scene, n_steps, repeats=3):
    """Seconds a step: the best of ``repeats`` compiled runs of ``n_steps``."""
    import jaxfsi

    jaxfsi.simulate(scene, n_steps=n_steps, progress=False)  # compiled and warm
    return min(jaxfsi.simulate(scene, n_steps=n_steps, progress=False).summary["run_s"]
               for _ in range(repeats)) / n_steps


def _gradient_cost(scene, name, n_steps, repeats=3):
    """``(gradient s, forward s)``: the best of ``repeats`` calls of each, compiled."""
    import jax
    import jax.numpy as jnp

    import jaxfsi

    def loss(params):
        return jnp.mean(_record(jaxfsi.rollout(scene, params, n_steps)[1], name) ** 2)

    params = scene.params
    forward = jax.jit(loss).lower(params).compile()
    grad = jax.jit(jax.grad(loss)).lower(params).compile()

    def best(fn):
        jax.block_until_ready(fn(params))
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(fn(params))
            times.append(time.perf_counter() - t0)
        return min(times)

    return best(grad), best(forward)


def worker(precision, quick):
    """Print each measurement of this process's revision as a JSON line."""
    import jax

    if precision == "float64":
        jax.config.update("jax_enable_x64", True)
    import jaxfsi

    n = 100 if quick else 400
    if precision == "float32":
        rigid = _run_s(jaxfsi.scenes.dam_break(dx=0.012), n)
        coupled = _run_s(jaxfsi.scenes.dam_break_elastic(dx=0.012), n)
        rows = {"fluid step, dam break H/50 float32 [ms]": 1e3 * rigid,
                "coupled step, dam break in elastic walls H/50 float32 [ms]": 1e3 * coupled,
                "coupled / rigid step": coupled / rigid}
    else:
        beam = jaxfsi.scenes.cantilever(mesh_size=0.0125, dynamic=True)
        column = jaxfsi.scenes.dam_break(dx=0.06, kernel="wendland")
        plate = jaxfsi.scenes.hydrostatic_plate(dx=0.1, water=1.0, kernel="wendland")
        small = jaxfsi.scenes.cantilever(mesh_size=0.05, dynamic=True, from_rest=True, periods=20,
                                         steps_per_period=50)
        m = 50 if quick else 200
        rows = {"solid step, dynamic cantilever H/8 linear covers float64 [ms]": 1e3 * _run_s(beam, n // 2)}
        for label, scene, record in (("dam break H/10", column, "p1"), ("cantilever", small, "solid_probes"),
                                     ("hydrostatic plate", plate, "solid_probes")):
            gradient, forward = _gradient_cost(scene, record, m)
            rows[f"gradient / forward, {label} float64"] = gradient / forward
            rows[f"forward run, {label} float64 [ms]"] = 1e3 * forward
            rows[f"gradient, {label} float64 [ms]"] = 1e3 * gradient
    for quantity, value in rows.items():
        print(json.dumps({"quantity": quantity, "value": value}), flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="the revision compared against (a commit)")
    parser.add_argument("--quick", action="store_true", help="1 repeat, fewer steps")
    parser.add_argument("--repeats", type=int, default=3,
                        help="worker runs a revision and precision (default 3)")
    parser.add_argument("--worker", choices=["float32", "float64"], help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        return worker(args.worker, args.quick)
    repeats = 1 if args.quick else args.repeats
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain", "jaxfsi"], cwd=ROOT, capture_output=True,
                                text=True, check=True).stdout.strip())
    with tempfile.TemporaryDirectory() as tmp:
        base_tree = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base_tree), args.base], cwd=ROOT,
                       check=True)
        try:
            trees = {"base": base_tree, "head": ROOT}
            readings = {}
            for _ in range(repeats):
                for precision in ("float32", "float64"):
                    for name, tree in trees.items():
                        command = [sys.executable, str(Path(__file__).resolve()), "--base", args.base,
                                   "--worker", precision] + (["--quick"] if args.quick else [])
                        rows, why = _results.json_lines(command, 3600, env={"PYTHONPATH": str(tree)})
                        if why:
                            raise SystemExit(f"trunk_cost: the {name} worker ({precision}) failed: {why}")
                        for row in rows:
                            readings.setdefault(row["quantity"], {}).setdefault(name, []).append(row["value"])
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base_tree)], cwd=ROOT, check=False)
    out = []
    for quantity, by in readings.items():
        base, new = min(by["base"]), min(by["head"])
        out.append({"quantity": quantity, "base": base, "head": new, "ratio": new / base,
                    "base_readings": by["base"], "head_readings": by["head"]})
    result = {"benchmark": "trunk_cost", **_results.provenance(), "base": args.base,
              "head": head + ("+changes" if dirty else ""), "repeats": repeats, "quick": args.quick,
              "rows": out}
    lines = [f"{result['date']}, {result['machine']}, jax {result['jax_version']}; base {args.base}, "
             f"head {result['head']}, best of {repeats}", "",
             "| quantity | base | head | head / base |", "|---|---|---|---|"]
    lines += [f"| {r['quantity']} | {r['base']:.4g} | {r['head']:.4g} | {r['ratio']:.3f} |" for r in out]
    _results.save("trunk_cost", result, lines, show=True)


if __name__ == "__main__":
    main()
