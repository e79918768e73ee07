"""PySPH 1.0b2's own 2D dam break (``pysph.examples.dam_break_2d``: a column 1 m wide and
2 m high in a 4 m x 4 m tank, WCSPH, Wendland quintic, the tank as particle layers), run
in PySPH's environment by ``peers.py``, its particles' h = 1.3 dx and mass dx^2 rho0 at
the ``--dx`` given (the example sets them for its default spacing only). Prints one JSON
line: the fluid particle count, the steps taken (adaptive), the run's wall time (after a
short run that compiles and caches the generated code, so compilation is left out) and
the surge front (the largest x [m] of the fluid within 3 dx of the floor, measured from
the tank's inner wall particles at x = 0) at each saved time.

    python pysph_dam_break.py --dx 0.04 --tf 1.0 --out DIR [--openmp]
"""

import argparse
import json
import os
import time

import numpy as np
import pysph.examples.dam_break_2d as example
from pysph.solver.utils import get_files, load


def run(dx, tf, out, openmp, pfreq):
    args = ["--dx", str(dx), "--tf", str(tf), "--pfreq", str(pfreq), "-d", out, "-q"]
    if openmp:
        args.append("--openmp")
    # The example makes its particles' h and mass, and its scheme's h0, from module constants
    # set for its default dx = 0.03 whatever --dx says (at dx 0.02 its particles are 2.25
    # times too heavy and the run blows up by t = 0.07 s); set them for this dx.
    example.dx, example.h, example.m = dx, example.hdx * dx, dx**2 * example.ro
    app = example.DamBreak2D(fname="dam_break_2d")
    start = time.perf_counter()
    app.run(args)
    return app, time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--dx", type=float, required=True)
    parser.add_argument("--tf", type=float, required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--openmp", action="store_true")
    parser.add_argument("--pfreq", type=int, default=20)
    args = parser.parse_args()
    run(args.dx, 4 * args.dx / 62.6, os.path.join(args.out, "warmup"), args.openmp, 10**6)  # compiles
    app, run_s = run(args.dx, args.tf, os.path.join(args.out, "run"), args.openmp, args.pfreq)
    t, front, n_fluid = [], [], None
    for name in get_files(os.path.join(args.out, "run"), "dam_break_2d"):
        data = load(name)
        fluid = data["arrays"]["fluid"]
        low = fluid.y < 3 * args.dx
        t.append(float(data["solver_data"]["t"]))
        front.append(float(np.max(fluid.x[low])) if np.any(low) else 0.0)
        n_fluid = int(fluid.get_number_of_particles())
    print(json.dumps({"code": "PySPH 1.0b2" + (" OpenMP" if args.openmp else " serial"),
                      "threads": int(os.environ.get("OMP_NUM_THREADS", os.cpu_count())) if args.openmp else 1,
                      "precision": "float64", "kernel": "WendlandQuintic", "h_over_dx": 1.3,
                      "support_over_dx": 2.0 * 1.3,
                      "n_fluid": n_fluid, "n_steps": int(app.solver.count),
                      "run_s": run_s, "t": t, "front": front}))


if __name__ == "__main__":
    main()
