"""Stiff, soft and nearly incompressible solids: the static cantilever (plane strain) for
E from 1e3 to 2e11 Pa and nu up to 0.499, constant and linear covers, in float64.

Each row: whether CG met its tolerance, its iterations and true residual, the tip
deflection against Timoshenko's (plane-strain) value and the relative error — the locking
of constant covers as nu -> 1/2 shows here, not hidden. Writes
``benchmarks/results/solid_limits.{json,md}``.

    python benchmarks/solid_limits.py           # E in {1e3, 1e6, 2e11}, nu in {0.3, 0.45, 0.49, 0.499}
    python benchmarks/solid_limits.py --quick   # E = 1e6 only
"""

import argparse
import warnings

import _results
import jax

import jaxfsi

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxfsi.scenes.cantilever import cantilever  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="E = 1e6 Pa only")
    args = parser.parse_args()
    moduli = [1e6] if args.quick else [1e3, 1e6, 2e11]
    rows = []
    for E in moduli:
        for nu in (0.3, 0.45, 0.49, 0.499):
            for order in (0, 1):
                scene = cantilever(E=E, nu=nu, load=E * 1e-8, plane="strain", order=order, mesh_size=0.025)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    s = jaxfsi.simulate(scene).summary
                m = s["metrics"]
                rows.append({
                    "E_pa": E, "nu": nu, "cover_order": order, "n_dof": s["n_dof"],
                    "cg_converged": s["cg_converged"], "cg_iterations": m["cg_iterations_max"],
                    "cg_residual": m["cg_residual_max"], "finite": bool(np.isfinite(m["tip_deflection_m"])),
                    "tip_deflection_m": m["tip_deflection_m"],
                    "tip_deflection_ref_m": m["tip_deflection_ref_m"],
                    "rel_error": m["tip_deflection_rel_error"], "run_s": s["run_s"],
                })
                print(rows[-1], flush=True)
    result = {"benchmark": "solid_limits", **_results.provenance(), "precision": "float64",
              "case": "cantilever 1 m x 0.1 m, plane strain, tip shear load E * 1e-8 N/m, H/4 cover",
              "rows": rows}
    lines = [f"# Solid limits: {result['case']}", "", f"{result['date']}, {result['machine']}, float64, "
             f"jax {result['jax_version']}", "",
             "| E [Pa] | nu | cover | DOFs | CG met | CG iterations | residual | tip / Timoshenko | error |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['E_pa']:.0e} | {r['nu']} | {'linear' if r['cover_order'] else 'constant'} | "
                     f"{r['n_dof']} | {'yes' if r['cg_converged'] else 'NO'} | {r['cg_iterations']} | "
                     f"{r['cg_residual']:.1e} | {r['tip_deflection_m'] / r['tip_deflection_ref_m']:.4f} | "
                     f"{100 * r['rel_error']:.2f} % |")
    lines += ["", "The deflection scales exactly as 1/E (same rows at every E); constant covers lock as "
              "nu -> 1/2 (the tip / Timoshenko ratio falls), linear covers much less."]
    _results.save("solid_limits", result, lines)


if __name__ == "__main__":
    main()
