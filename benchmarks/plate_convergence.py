"""The hydrostatic plate at three fluid resolutions: mean mid-span deflection
over [0.25, 0.5] s against thin-plate theory and against the NMM plate alone under the
water's weight, with each run's time. Writes ``benchmarks/results/plate_convergence.{json,md}``.

    python benchmarks/plate_convergence.py           # dx 0.1, 0.05, 0.025 m (float64)
    python benchmarks/plate_convergence.py --quick   # dx 0.1, 0.05 m
"""

import argparse
import time

import _results
import jax

jax.config.update("jax_enable_x64", True)

import jaxfsi  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two resolutions")
    args = parser.parse_args()
    rows = []
    for dx in (0.1, 0.05) if args.quick else (0.1, 0.05, 0.025):
        t0 = time.perf_counter()
        scene = jaxfsi.scenes.hydrostatic_plate(dx=dx)
        s = jaxfsi.simulate(scene, progress=False).summary
        wall_s = time.perf_counter() - t0
        m = s["metrics"]
        alone = m["midspan_deflection_solid_alone_m"]
        rows.append({"dx_m": dx, "n_fluid": s["n_fluid"], "n_steps": s["n_steps"],
                     "deflection_m": m["midspan_deflection_m"], "ref_m": m["midspan_deflection_ref_m"],
                     "rel_error": m["midspan_deflection_rel_error"], "solid_alone_m": alone,
                     "vs_solid_alone": m["midspan_deflection_m"] / alone - 1.0,
                     "ringing_m": m["midspan_ringing_m"], "run_s": s["run_s"], "wall_s": wall_s})
    result = {"benchmark": "plate_convergence", **_results.provenance(), "precision": "float64",
              "quick": args.quick, "rows": rows}
    lines = ["# Hydrostatic plate: mid-span deflection against fluid resolution", "",
             f"{result['date']}, {result['machine']}, jax {result['jax_version']}, float64"
             + (" (--quick)" if args.quick else ""), "",
             "| dx [m] | fluid particles | steps | deflection [m] | vs thin-plate theory | "
             "vs the NMM plate alone | ringing [m] | run [s] | all [s] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['dx_m']} | {r['n_fluid']} | {r['n_steps']} | {r['deflection_m']:.4e} | "
                     f"{100 * (r['deflection_m'] / r['ref_m'] - 1):+.2f} % | "
                     f"{100 * r['vs_solid_alone']:+.2f} % | "
                     f"{r['ringing_m']:.2e} | {r['run_s']:.1f} | {r['wall_s']:.1f} |")
    lines += ["", f"Thin-plate theory w = q L^4 / (384 D) = {rows[0]['ref_m']:.4e} m; the NMM plate alone "
              f"(0.025 m linear covers, plane strain) under the same load: {rows[0]['solid_alone_m']:.4e} m "
              "(shear and the clamps' patch width make a 0.05 m thick plate ~2 % softer than thin-plate "
              "theory). Dummy boundary particles, reaction loads, dissipative Newmark (gamma = 0.6)."]
    _results.save("plate_convergence", result, lines, show=True)


if __name__ == "__main__":
    main()
