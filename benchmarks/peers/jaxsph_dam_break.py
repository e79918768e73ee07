"""jax-sph 0.1.0's dam break (its v0.1.0 source's ``cases/db.py``, WCSPH with the
"boundary-condition trick" walls, quintic spline) set to the same column as PySPH's
example (1 m wide, 2 m high, g = 9.81, u_ref = sqrt(2 g H), c = 10 u_ref) in a 4 m x 4 m
tank, run in jax-sph's environment by ``peers.py``. Prints one JSON line: the fluid
particle count, the steps, the loop's wall time as jax-sph reports it (after its compile
step) and the surge front (the largest x [m] of the fluid within 3 dx of the floor,
measured from the tank's inner face) at each saved step.

    python jaxsph_dam_break.py --src JAX_SPH_V0.1.0 --dx 0.04 --tf 1.0 --out DIR [--dtype float32]
"""

import argparse
import contextlib
import glob
import io
import json
import math
import os
import re
import sys


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--src", required=True, help="jax-sph's v0.1.0 source (main.py, cases/)")
    parser.add_argument("--dx", type=float, required=True)
    parser.add_argument("--tf", type=float, required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--dtype", default="float32", choices=("float32", "float64"))
    parser.add_argument("--write-every", type=int, default=50)
    parser.add_argument("--kernel", default="WC2K", choices=("WC2K", "QSK"),
                        help="Wendland C2 at h = 1.3 dx (PySPH's choice) or jax-sph's quintic at h = dx")
    args = parser.parse_args()
    os.environ["JAX_PLATFORMS"] = "cpu"
    sys.path.insert(0, args.src)
    from jax import config
    from main import load_embedded_configs  # jax-sph's own config chain (v0.1.0's main.py)
    from omegaconf import OmegaConf

    g, H = 9.81, 2.0
    cli = OmegaConf.from_dotlist([
        f"config={os.path.join(args.src, 'cases', 'db.yaml')}", "gpu=-1", f"dtype={args.dtype}",
        f"case.dx={args.dx}", f"case.g_ext_magnitude={g}", f"case.u_ref={math.sqrt(2 * g * H)}",
        "case.special.L=1.0", f"case.special.H={H}", "case.special.L_wall=4.0", "case.special.H_wall=4.0",
        f"kernel.name={args.kernel}",  # WC2K: jax-sph's Wendland C2 at h = 1.3 dx
        "solver.dt=null", f"solver.t_end={args.tf}", "io.write_type=[h5]",
        f"io.write_every={args.write_every}", f"io.data_path={args.out}"])
    cfg = load_embedded_configs(cli)
    if cfg.dtype == "float64":
        config.update("jax_enable_x64", True)
    from jax_sph.io_state import read_h5
    from jax_sph.simulate import simulate
    from jax_sph.utils import Tag

    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        simulate(cfg)
    text = printed.getvalue()
    run_s = float(re.search(r"time: ([0-9.]+) s", text).group(1))
    dt = float(re.search(r"dt_final\s*:\s*([0-9.eE+-]+)", text).group(1))
    wall = cfg.solver.n_walls * args.dx  # the tank's inner face, from the box's origin
    t, front, n_fluid, n_steps = [], [], None, None
    for name in sorted(glob.glob(os.path.join(args.out, "**", "traj_*.h5"), recursive=True)):
        state = read_h5(name, array_type="numpy")
        fluid = state["tag"] == Tag.FLUID
        x, y = state["r"][fluid, 0] - wall, state["r"][fluid, 1] - wall
        low = y < 3 * args.dx
        step = int(re.search(r"traj_(\d+)", name).group(1))
        t.append(step * dt)
        front.append(float(x[low].max()) if low.any() else 0.0)
        n_fluid = int(fluid.sum())
    n_steps = int(cfg.solver.t_end / dt)
    support = {"WC2K": 2.0 * 1.3, "QSK": 3.0}[args.kernel]  # in dx
    print(json.dumps({"code": "jax-sph 0.1.0", "threads": os.cpu_count(), "precision": args.dtype,
                      "kernel": {"WC2K": "WendlandC2", "QSK": "QuinticSpline"}[args.kernel],
                      "h_over_dx": 1.3 if args.kernel == "WC2K" else 1.0, "support_over_dx": support,
                      "n_fluid": n_fluid, "n_steps": n_steps, "run_s": run_s, "t": t, "front": front}))


if __name__ == "__main__":
    main()
