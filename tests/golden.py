"""Golden runs: a short float64 run of every built-in scene (fluid, solid, coupled,
cracking) and of the options that change which code a step runs, reduced to numbers
that a rebuilt trunk must reproduce (``tests/test_golden.py``).

``python tests/golden.py`` records them into ``tests/data/golden.json`` (run it only
when a change of results is intended, and say so in the commit). Each case keeps every
summary entry that is not a timing, a digest of each record and series, and a digest of
the final state's fields by their meaning (fluid x, v, rho; the solid's u, v, a; the
boundary particles), so that renaming the state's classes does not change the record.
"""

import json
import math
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxfsi  # noqa: E402
from jaxfsi.summary import strict  # noqa: E402  (JSON with null for a non-finite float)

DATA = Path(__file__).parent / "data" / "golden.json"

#: summary entries that depend on the machine, not on the physics
TIMINGS = ("compile_s", "run_s", "particle_steps_per_s")

#: name -> (scene function, keywords, n_steps); each case a different path through the step
CASES = {
    "tank-rigid-dummy": ("hydrostatic-tank", dict(dx=0.05, depth=0.3, walls="rigid"), 40),
    "tank-rigid-virtual": ("hydrostatic-tank", dict(dx=0.05, depth=0.3, walls="rigid", wall_model="virtual"),
                           40),
    "tank-nmm": ("hydrostatic-tank", dict(dx=0.05, depth=0.3, mesh_size=0.1), 40),
    "dam-break": ("dam-break", dict(dx=0.06), 40),
    "dam-break-virtual-wendland": ("dam-break", dict(dx=0.06, wall_model="virtual", kernel="wendland"), 40),
    "dam-break-elastic": ("dam-break-elastic", dict(dx=0.06), 40),
    "hydrostatic-plate": ("hydrostatic-plate", dict(dx=0.1, water=1.0), 40),
    "hydrostatic-plate-impedance": ("hydrostatic-plate", dict(dx=0.1, water=1.0, interface_impedance=True,
                                                               kernel="wendland"), 40),
    "elastic-gate": ("elastic-gate", dict(dx=0.01), 40),
    "elastic-gate-relaxed": ("elastic-gate", dict(dx=0.01, load_relaxation=0.5), 40),
    "cantilever-static": ("cantilever", dict(mesh_size=0.05), 1),
    "cantilever-dynamic": ("cantilever", dict(mesh_size=0.05, dynamic=True), 40),
    "cantilever-order0": ("cantilever", dict(mesh_size=0.05, order=0), 1),
    "oscillating-plate": ("oscillating-plate", dict(), 40),
    "csm3-beam": ("csm3-beam", dict(), 20),
    "hanging-block": ("hanging-block", dict(), 40),
    "koyna-hydrostatic": ("koyna-dam", dict(mesh_size=3.0, dt=0.02, reservoir="hydrostatic", t0=2e5), 60),
    "koyna-sph": ("koyna-dam", dict(mesh_size=3.0, dx=3.0, load_ramp=4.0, damping=2.0), 60),
}


#: (case, part, entry) -> the relative bound (at most 1e-9) an entry is reproduced to where an
#: operation changed on purpose; every other entry to test_golden.RTOL
TOLERANCES = {
    # dt became a constant of every compiled step (coupled runs passed it as an argument): the
    # cracking solid's Newmark system, rebuilt inside the step, folds 1/(beta dt^2) when compiled;
    # CG's relative residual, a round-off quantity, moves by 3e-11 of itself (all else bitwise)
    ("koyna-sph", "records", "cg_residual"): 1e-9,
}


def build(case: str):
    """The case's scene and step count."""
    name, keywords, n_steps = CASES[case]
    return jaxfsi.scenes.REGISTRY[name](**keywords), n_steps


def final_fields(result) -> dict:
    """The final state's arrays by meaning (the map from the state's layout to names)."""
    state = result.final
    fields = {}
    fluid = state.fluid
    if fluid is not None:
        fields.update({"fluid.x": fluid.x, "fluid.v": fluid.v, "fluid.rho": fluid.rho,
                       "fluid.active": fluid.active, "fluid.dv_dt": fluid.dv_dt,
                       "fluid.drho_dt": fluid.drho_dt})
    if state.wall is not None:
        wall = state.wall
        fields.update({"boundary.x": wall.x, "boundary.v": wall.v, "boundary.size": wall.size})
    solid = state.solid
    if solid is not None:
        fields.update({"solid.u": solid.motion.u, "solid.v": solid.motion.v, "solid.a": solid.motion.a})
        if solid.fracture is not None:
            fields["crack.tip"] = solid.fracture.cracks.tip
            fields["crack.segments"] = solid.fracture.cracks.segments
    fields["t"] = state.t
    return fields


def digest(a) -> dict:
    """Shape and three sums of an array: sum |a|, sum a^2 and sum w a with fixed weights w
    in [0.5, 1.5] (which sees a permutation or a change of sign)."""
    a = np.asarray(a, dtype=np.float64).ravel()
    w = 1.0 + 0.5 * np.sin(np.arange(a.size, dtype=np.float64))
    finite = np.isfinite(a)
    a = np.where(finite, a, 0.0)
    return {"size": int(a.size), "n_nonfinite": int(np.sum(~finite)), "abs": float(np.sum(np.abs(a))),
            "sq": float(np.sum(a * a)), "weighted": float(np.sum(w * a)),
            "weighted_abs": float(np.sum(w * np.abs(a)))}


def flatten(tree, prefix="") -> dict:
    """A nested dict/list/array summary entry as ``{dotted name: number or digest}``."""
    out = {}
    if isinstance(tree, dict):
        for key, value in tree.items():
            out.update(flatten(value, f"{prefix}{key}."))
    elif isinstance(tree, (list, tuple, np.ndarray, jax.Array)) and not isinstance(tree, str):
        arr = np.asarray(_nan_for_null(tree))
        if arr.dtype.kind in "fiub" and arr.ndim > 0:
            out[prefix[:-1]] = digest(arr)
        elif arr.ndim == 0 and arr.dtype.kind in "fiub":
            out[prefix[:-1]] = arr.item()
        else:
            out[prefix[:-1]] = [str(x) for x in tree]
    else:
        out[prefix[:-1]] = tree
    return out


def _nan_for_null(tree):
    """summary.json writes a non-finite number as null: NaN again, for the digest."""
    if isinstance(tree, (list, tuple)) and any(v is None for v in tree):
        return [math.nan if v is None else v for v in tree]
    return tree


def records_of(result) -> dict:
    """Every record by name (a solid scene's records are a dict too)."""
    return {name: np.asarray(value) for name, value in flatten_records(result.records).items()}


def flatten_records(records, prefix=""):
    out = {}
    if isinstance(records, dict):
        for key, value in records.items():
            out.update(flatten_records(value, f"{prefix}{key}."))
    elif hasattr(records, "_fields"):
        for key in records._fields:
            out.update(flatten_records(getattr(records, key), f"{prefix}{key}."))
    elif records is not None:
        out[prefix[:-1]] = records
    return out


def run(case: str) -> dict:
    """The numbers of one golden case."""
    scene, n_steps = build(case)
    result = jaxfsi.simulate(scene, n_steps=n_steps, progress=False)
    summary = {k: v for k, v in result.summary.items() if k not in (*TIMINGS, "series", "run")}
    return {
        "n_steps": n_steps,
        "summary": flatten(summary),
        "series": flatten(result.summary.get("series", {})),
        "records": {name: digest(value) for name, value in records_of(result).items()},
        "final": {name: digest(value) for name, value in final_fields(result).items()},
    }


def main(cases):
    data = json.loads(DATA.read_text()) if DATA.exists() else {}
    for case in cases:
        print(case, file=sys.stderr, flush=True)
        data[case] = strict(run(case))
        DATA.parent.mkdir(exist_ok=True)
        DATA.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:] or list(CASES))
