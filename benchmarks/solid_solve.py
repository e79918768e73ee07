"""Solid solve: the NMM solver's static solve and Newmark step against scipy's direct solvers.

A clamped cantilever under a parabolic tip shear (``jaxfsi.scenes.cantilever``) at about
1e3, 1e4 and 1e5 DOFs, constant covers (order 0, 2 DOF a patch) for the ladder and one
row a size with first-order covers (order 1, 6 DOF a patch). On each mesh, side by side:

* ``static_s``: one compiled static solve (the matrix-free PCG, rtol 1e-10), best of
  a few repeats;
* ``step_s``: one average-acceleration Newmark step (the beam released from its static
  deflection, dt = first-mode period / 100), best compiled chunk of 10 steps / 10, after a
  warm-up chunk, the Newmark system built once beforehand as ``simulate`` does (timed
  apart as ``system_build_s``);
* ``scipy_spsolve_s``: ``scipy.sparse.linalg.spsolve`` (SuperLU) of the same static system
  K_ff u_f = f_f, the stiffness assembled from ``elastic.element_matrices``; the call
  only, best of a few repeats (assembly timed apart as ``scipy_assembly_s``);
* ``splu_solve_s``: the Newmark step's own system (K + M / (beta dt^2)) factorised once by
  ``scipy.sparse.linalg.splu`` (``splu_factor_s``, apart) and solved with those factors,
  what a step on a prefactored system pays; ``scipy_spsolve_effective_s`` the same system
  by ``spsolve`` (a factorisation a call);

and the relative difference of the CG and spsolve static solutions. float64 throughout
(scipy is a benchmark-only dependency). Writes ``benchmarks/results/solid_solve.{json,md}``.

    python benchmarks/solid_solve.py           # full: 1e3, 1e4, 1e5 DOFs, orders 0 and 1
    python benchmarks/solid_solve.py --quick   # under a minute: the 1e3-DOF rows only
"""

import argparse
import hashlib
import subprocess
import sys
import time
import warnings
from pathlib import Path

import _results

# (label, cover order, beam length [m], height [m], cells across the height): the mesh
# size is height / cells, so the mesh lines follow the top, bottom and free end. The
# 1e5-DOF beams are taller (aspect 4 instead of 10) so that the CG still converges.
CASES = [
    ("1e3", 0, 1.0, 0.1, 7),
    ("1e4", 0, 1.0, 0.1, 22),
    ("1e5", 0, 2.0, 0.5, 112),
    ("1e3", 1, 1.0, 0.1, 4),
    ("1e4", 1, 1.0, 0.1, 12),
    ("1e5", 1, 2.0, 0.5, 64),
]
CHUNK = 10          # Newmark steps a compiled chunk
REL_DIFF_OK = 1e-6  # CG against spsolve: above this the row is wrong
MIN_TIMING_S = 2.0  # small cases: repeat a timing until this much time is spent


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def best_of(fn, repeats, budget_s=MIN_TIMING_S):
    """(best wall time [s], last result) of ``fn()`` over at least ``repeats`` calls, more
    (up to 25) while they take under ``budget_s`` in all: on a shared machine a single
    call can be slowed many times over, and the best of many is the stable figure."""
    best, out, total, n = None, None, 0.0, 0
    while n < repeats or (total < budget_s and n < 25):
        t0 = time.perf_counter()
        out = fn()
        elapsed = time.perf_counter() - t0
        best = elapsed if best is None else min(best, elapsed)
        total += elapsed
        n += 1
    return best, out


def free_matrix(A, diagonal, elements, n_patches, k, free, np, sp):
    """The CSC matrix on the ``free`` DOFs of element matrices ``A`` (ne, 3k, 3k) plus a
    diagonal part (n_patches, k) (None: none)."""
    n_el = A.shape[0]
    dof = (elements[:, :, None] * k + np.arange(k)).reshape(n_el, 3 * k)  # slot j*k + c
    rows = np.repeat(dof, 3 * k, axis=1).ravel()
    cols = np.tile(dof, (1, 3 * k)).ravel()
    K = sp.coo_matrix((A.ravel(), (rows, cols)), shape=(n_patches * k, n_patches * k)).tocsc()
    if diagonal is not None:
        K = K + sp.diags(np.asarray(diagonal).ravel())
    K_ff = K[free][:, free].tocsc()
    K_ff.sort_indices()
    return K_ff


def assemble(scene, jax, jnp, np, sp, elastic, nmm_step):
    """K_ff (CSC) and f_f of the static system on the free DOFs, the free mask, and the
    time [s] of the element matrices (compiled) plus the sparse assembly."""
    solid = scene.solid
    model = solid.structure.model
    k, n = model.dofs_per_patch, solid.n_patches
    n_el = solid.elements.shape[0]
    fn = jax.jit(lambda params, Q, u: elastic.element_matrices(model, params, Q, u, n_el))
    zero = jnp.zeros_like(solid.u0)
    jax.block_until_ready(fn(scene.params, solid.quadrature, zero))  # compile
    t0 = time.perf_counter()
    A = np.asarray(fn(scene.params, solid.quadrature, zero))  # (ne, 3k, 3k)
    free = np.asarray(solid.free).ravel() > 0
    K_ff = free_matrix(A, None, np.asarray(solid.elements), n, k, free, np, sp)
    assembly_s = time.perf_counter() - t0
    f = np.asarray(nmm_step.external_force(solid, scene.params)).ravel()
    return K_ff, f[free], free, assembly_s


def prefactored(constants, solid, f_f, repeats, np, sp, spla):
    """scipy on the Newmark step's own system (K + M / (beta dt^2), as the step builds it
    once a run) on the free DOFs: SuperLU's factorisation (``splu``, timed apart), one solve
    with those factors (what a step would pay), ``spsolve`` of the same system (a factorisation
    a call), and the solve's relative residual."""
    system = constants.solid.system
    free = np.asarray(solid.free).ravel() > 0
    k = solid.structure.model.dofs_per_patch
    A_ff = free_matrix(np.asarray(system.A), None if system.diagonal is None else np.asarray(system.diagonal),
                       np.asarray(solid.elements), solid.n_patches, k, free, np, sp)
    factor_s, lu = best_of(lambda: spla.splu(A_ff), repeats)
    solve_s, x = best_of(lambda: lu.solve(f_f), repeats)
    spsolve_s, _ = best_of(lambda: spla.spsolve(A_ff, f_f), repeats)
    residual = float(np.linalg.norm(A_ff @ x - f_f) / np.linalg.norm(f_f))
    return {"splu_factor_s": factor_s, "splu_solve_s": solve_s, "scipy_spsolve_effective_s": spsolve_s,
            "splu_relative_residual": residual, "splu_nnz_factors": int(lu.L.nnz + lu.U.nnz)}


def measure_case(label, order, length, height, cells, repeats):
    import jax
    import jax.numpy as jnp
    import numpy as np
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    import jaxfsi
    from jaxfsi import driver
    from jaxfsi import step as step_mod
    from jaxfsi.nmm import elastic
    from jaxfsi.nmm import step as nmm_step
    from jaxfsi.scenes.cantilever import cantilever, timoshenko_tip_deflection

    h = height / cells
    tag = f"{label} DOFs, order {order}"
    log(f"[{tag}] building the cover (h = {h:.4g} m)")
    t0 = time.perf_counter()
    scene = cantilever(length=length, height=height, mesh_size=h, order=order)
    setup_s = time.perf_counter() - t0
    solid = scene.solid
    S = solid.structure
    k = S.model.dofs_per_patch
    n_patches = solid.cover.n_patches  # S.n_patches counts spare capacity too
    n_dof = n_patches * k
    agg = solid.aggregates
    precond = "block Jacobi" if agg is None else f"block Jacobi + coarse ({agg.n_groups} aggregates)"
    log(f"[{tag}] {n_patches} patches, {n_dof} DOFs, {solid.cover.n_elements} elements, "
        f"setup {setup_s:.1f} s; static solve")

    # Static: compile once, best of `repeats` solves.
    t0 = time.perf_counter()
    static = jax.jit(nmm_step.static).lower(solid, scene.params).compile()
    static_compile_s = time.perf_counter() - t0
    static_s, (state, rec) = best_of(lambda: jax.block_until_ready(static(solid, scene.params)),
                                     repeats)
    u_cg = np.asarray(state.motion.u).ravel()
    tip = -float(rec.probes[0, 1])
    tip_ref = timoshenko_tip_deflection(length, height, 2.0e11, 0.3, 1.0e3)
    log(f"[{tag}] static {static_s:.3g} s, {int(rec.info.cg_iterations)} CG iterations; scipy")

    # scipy: the same system, assembled from the element matrices, the same clamp.
    K_ff, f_f, free, assembly_s = assemble(scene, jax, jnp, np, sp, elastic, nmm_step)
    spsolve_s = rel_diff = sp_residual = None
    spsolve_note = ""
    with warnings.catch_warnings():
        warnings.simplefilter("error", spla.MatrixRankWarning)
        try:
            spsolve_s, u_f = best_of(lambda: spla.spsolve(K_ff, f_f), repeats)
        except (spla.MatrixRankWarning, RuntimeError) as e:
            spsolve_note = f"spsolve: {e} (K_ff singular)"
    if spsolve_s is not None:
        sp_residual = float(np.linalg.norm(K_ff @ u_f - f_f) / np.linalg.norm(f_f))
        if not np.all(np.isfinite(u_f)) or not sp_residual < 1e-8:
            spsolve_note = (f"spsolve returned a non-solution (relative residual {sp_residual:.3g}): "
                            "K_ff numerically singular")
            spsolve_s = None
        else:
            rel_diff = float(np.linalg.norm(u_cg[free] - u_f) / np.linalg.norm(u_f))
    log(f"[{tag}] spsolve {spsolve_s} s, rel diff {rel_diff}; dynamic scene")

    # Dynamic: released from the static deflection (the scene does its own static solve).
    t0 = time.perf_counter()
    dyn = cantilever(length=length, height=height, mesh_size=h, order=order, dynamic=True,
                     steps_per_period=100)
    state0 = jax.block_until_ready(jax.jit(jaxfsi.initial_state)(dyn, dyn.params))
    dynamic_setup_s = time.perf_counter() - t0

    # As simulate runs a chunk: the (linear) Newmark system built once a run (step.init).
    build = jax.jit(step_mod.init)
    constants = jax.block_until_ready(build(dyn, dyn.params))  # compile
    system_s, _ = best_of(lambda: jax.block_until_ready(build(dyn, dyn.params)), repeats)

    parts = dyn.parts
    run_chunk, step_compile_s = driver.compiled_chunk(parts, CHUNK, dyn.params, constants, state0)
    state, records = jax.block_until_ready(run_chunk(parts, dyn.params, constants, state0))  # warm-up
    times, iters, converged = [], [int(np.max(records.solid.info.cg_iterations))], \
        [bool(np.all(records.solid.info.converged))]
    while len(times) < repeats or (sum(times) < MIN_TIMING_S and len(times) < 25):
        t0 = time.perf_counter()
        state, records = jax.block_until_ready(run_chunk(parts, dyn.params, constants, state))
        times.append(time.perf_counter() - t0)
        iters.append(int(np.max(records.solid.info.cg_iterations)))
        converged.append(bool(np.all(records.solid.info.converged)))
    finite = bool(np.all(np.isfinite(np.asarray(state.solid.motion.u))))
    step_s = min(times) / CHUNK
    log(f"[{tag}] step {step_s:.3g} s, max {max(iters)} CG iterations; splu of the step's system")
    lu = prefactored(constants, dyn.solid, f_f, repeats, np, sp, spla)

    return {
        "case": f"{label} DOFs, order {order}",
        "size": label,
        "order": order,
        "length_m": length,
        "height_m": height,
        "mesh_size_m": h,
        "n_dof": n_dof,
        "n_free_dof": int(free.sum()),
        "n_patches": n_patches,
        "n_elements": solid.cover.n_elements,
        "precision": "float64" if solid.u0.dtype == jnp.float64 else "float32",
        "preconditioner": precond,
        "cg_rtol": S.options.rtol,
        "setup_s": setup_s,
        "static_compile_s": static_compile_s,
        "static_s": static_s,
        "cg_iterations_static": int(rec.info.cg_iterations),
        "cg_residual_static": float(rec.info.cg_residual),
        "cg_converged_static": bool(rec.info.converged),
        "dynamic_setup_s": dynamic_setup_s,
        "dt_s": dyn.dt,
        "step_compile_s": step_compile_s,
        "system_build_s": system_s,
        "step_s": step_s,
        "step_s_mean": sum(times) / len(times) / CHUNK,
        "steps_timed": CHUNK * len(times),
        "cg_iterations_step_max": max(iters),
        "cg_iterations_step_max_timed": max(iters[1:]),
        "cg_iterations_step_first_chunk": iters[0],
        "cg_converged_steps": all(converged),
        "dynamic_finite": finite,
        "scipy_assembly_s": assembly_s,
        "scipy_nnz": int(K_ff.nnz),
        "scipy_spsolve_s": spsolve_s,
        "scipy_relative_residual": sp_residual,
        "scipy_note": spsolve_note,
        "rel_diff_vs_spsolve": rel_diff,
        "rel_diff_ok": None if rel_diff is None else rel_diff < REL_DIFF_OK,
        "spsolve_over_step": None if spsolve_s is None else spsolve_s / step_s,
        "spsolve_over_static": None if spsolve_s is None else spsolve_s / static_s,
        **lu,
        "splu_solve_over_step": lu["splu_solve_s"] / step_s,
        "tip_deflection_m": tip,
        "tip_deflection_timoshenko_m": tip_ref,
    }


def fmt(x, spec=".3g"):
    return "n/a" if x is None else format(x, spec)


def write_markdown(result, rows):
    lines = [
        "# Solid solve: NMM static solve and Newmark step against scipy spsolve (cantilever)",
        "",
        f"{result['date']}, {result['machine']}, jax {result['jax_version']}, scipy "
        f"{result['scipy_version']}, {result['precision']}" + (" (--quick)" if result["quick"] else "")
        + ("" if result["complete"] else " (INCOMPLETE: the run stopped before its last case)"),
        "",
        f"jaxfsi at {result['git_commit']}"
        + (f" with {', '.join(result['jaxfsi_modified'])} modified (diff sha1 "
           f"{result['jaxfsi_diff_sha1']})" if result["jaxfsi_modified"] else "")
        + f"; solver: {result['cg']} Preconditioner: "
        + ", ".join(sorted({r['preconditioner'] for r in rows}))
        + f"; CG rtol {', '.join(sorted({format(r['cg_rtol'], 'g') for r in rows}))}.",
        "",
        "| case | DOFs | patches | elements | static [s] | CG it. static | step [s] | "
        "CG it. step (max) | system [s] | spsolve [s] | assembly [s] | spsolve / step | "
        "rel. diff CG vs spsolve | splu factor [s] | splu solve [s] | spsolve, step's system [s] | "
        "splu solve / step | setup [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['n_dof']} | {r['n_patches']} | {r['n_elements']} | "
            f"{fmt(r['static_s'])} | {r['cg_iterations_static']} | {fmt(r['step_s'])} | "
            f"{r['cg_iterations_step_max']} | {fmt(r['system_build_s'])} | {fmt(r['scipy_spsolve_s'])} | "
            f"{fmt(r['scipy_assembly_s'])} | {fmt(r['spsolve_over_step'], '.2f')} | "
            f"{fmt(r['rel_diff_vs_spsolve'], '.1e')} | {fmt(r['splu_factor_s'])} | "
            f"{fmt(r['splu_solve_s'])} | "
            f"{fmt(r['scipy_spsolve_effective_s'])} | {fmt(r['splu_solve_over_step'], '.3f')} | "
            f"{r['setup_s']:.1f} |"
        )
    lines.append("")
    for order in sorted({r["order"] for r in rows}):
        sub = [r for r in rows if r["order"] == order]
        ratios = [r["spsolve_over_step"] for r in sub]
        sizes = ", ".join(f"{r['size']}: {fmt(r['spsolve_over_step'], '.2f')}" for r in sub)
        if any(x is None for x in ratios):
            verdict = "not decided (spsolve skipped on some sizes)"
        elif all(x > 1 for x in ratios):
            verdict = "MET (the step is faster at every size)"
        else:
            slow = ", ".join(r["size"] for r in sub if r["spsolve_over_step"] <= 1)
            verdict = f"NOT MET (the step is slower than spsolve at {slow} DOFs)"
        lines.append(f"Target, order {order} (Newmark step faster than scipy spsolve at every "
                     f"size, spsolve / step > 1): {verdict}; ratios {sizes}.")
        lines.append("")
        big = [r for r in sub if r["size"] in ("1e4", "1e5")]
        faster = [r["size"] for r in big if r["splu_solve_over_step"] > 1]
        lines.append(f"Target, order {order} (Newmark step faster than one solve with prefactored splu "
                     f"factors at 1e4 and 1e5 DOFs, splu solve / step > 1): "
                     + ("not decided (no 1e4 or 1e5 row)" if not big else
                        "MET" if len(faster) == len(big) else
                        "NOT MET" + (f" (faster at {', '.join(faster)} only)" if faster else ""))
                     + "; ratios " + ", ".join(f"{r['size']}: {r['splu_solve_over_step']:.3f}" for r in sub)
                     + ".")
        lines.append("")
    for r in rows:
        notes = []
        if r["rel_diff_ok"] is False:
            notes.append(f"WRONG ROW: CG and spsolve differ by {r['rel_diff_vs_spsolve']:.2g} "
                         f"(more than {REL_DIFF_OK:g})")
        if not r["cg_converged_static"]:
            notes.append(f"the static CG reports converged = false (true relative residual "
                         f"{r['cg_residual_static']:.2g} after {r['cg_iterations_static']} "
                         f"iterations, against rtol {r['cg_rtol']:g})"
                         + ("" if r["rel_diff_vs_spsolve"] is None else
                            f", yet it agrees with spsolve to {r['rel_diff_vs_spsolve']:.1e}"))
        if not r["cg_converged_steps"]:
            notes.append("a Newmark step's CG reports converged = false")
        if not r["dynamic_finite"]:
            notes.append("the dynamic run went non-finite")
        if r["scipy_note"]:
            notes.append(r["scipy_note"])
        if notes:
            lines += [f"{r['case']}: " + "; ".join(notes) + ".", ""]
    lines += [
        "static: one compiled static solve (the solver's matrix-free PCG, its products by the "
        "assembled block rows, rtol 1e-10 on the relative residual), best of the repeats "
        "(at least 3, more while they "
        f"take under {MIN_TIMING_S:g} s in all). step: one average-acceleration "
        f"Newmark step (dt = Euler-Bernoulli first-mode period / 100, the beam released from "
        f"its static deflection), best compiled chunk of {CHUNK} steps / {CHUNK} (the same repeat rule), "
        f"after a "
        "warm-up chunk, the Newmark system (element matrices, preconditioner) built once a run as "
        "`simulate` does (its time is system [s]), with the dense inverse of the system where "
        "it has at most `SolverOptions.dense_max_dofs` (2500) DOFs, whose product is CG's "
        "preconditioner (1 CG iteration: its first is the direct solve), otherwise the guess is "
        "the projection on the recycled past corrections; CG it. step is the most iterations of any "
        "step run. spsolve: "
        "`scipy.sparse.linalg.spsolve` (SuperLU, COLAMD ordering) of K_ff u_f = f_f on the "
        "free DOFs, the call only, best of the repeats; splu: the step's own system (K + M / "
        "(beta dt^2), built once a run as the step builds it) factorised once by "
        "`scipy.sparse.linalg.splu` (factor [s]) and one solve with its factors (solve [s], "
        "what a step on a prefactored system pays), and `spsolve` of that system (factorising "
        "at every call); assembly: the element matrices "
        "(`elastic.element_matrices`, compiled) and the CSC matrix of the free DOFs. setup: the "
        "host-side scene build (cover, quadrature, loads). Order 0: constant covers, 2 DOF a "
        "patch; order 1: linear covers, 6 DOF a patch. 1e3 and 1e4 DOFs: beam 1 m x 0.1 m; "
        "1e5 DOFs: 2 m x 0.5 m.",
    ]
    _results.save("solid_solve", result, lines)
    return lines


def provenance():
    """The commit and the jaxfsi files modified in the work tree (the solver is being worked
    on: a row belongs to the code that produced it)."""
    root = Path(__file__).resolve().parent.parent

    def git(*a):
        try:
            return subprocess.run(["git", *a], cwd=root, capture_output=True, text=True,
                                  check=True).stdout
        except (OSError, subprocess.CalledProcessError):
            return None

    head = (git("rev-parse", "--short", "HEAD") or "").strip() or None
    status = git("status", "--porcelain", "-uall", "--", "jaxfsi") or ""
    modified = sorted(line[3:] for line in status.splitlines() if line.strip())
    digest = None
    if modified:
        h = hashlib.sha1((git("diff", "HEAD", "--", "jaxfsi") or "").encode())
        for line in status.splitlines():
            if line.startswith("??") and (root / line[3:]).is_file():
                h.update((root / line[3:]).read_bytes())  # untracked files too
        digest = h.hexdigest()[:12]
    return head, modified, digest


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the 1e3-DOF rows only, under a minute")
    args = parser.parse_args()

    import jax

    jax.config.update("jax_enable_x64", True)
    import scipy

    # Import the solver before reading the work tree's state (it is being worked on).
    from jaxfsi.nmm import cg, elastic  # noqa: F401
    from jaxfsi.scenes import cantilever  # noqa: F401

    commit, modified, digest = provenance()
    repeats = 2 if args.quick else 3
    cases = [c for c in CASES if not args.quick or c[0] == "1e3"]
    result = {
        "benchmark": "solid_solve",
        **_results.provenance(),
        "scipy_version": scipy.__version__,
        "quick": args.quick,
        "precision": "float64",
        "git_commit": commit,
        "jaxfsi_modified": modified,
        "jaxfsi_diff_sha1": digest,
        "cg": cg.__doc__.strip().splitlines()[0],
        "repeats": repeats,
        "chunk_steps": CHUNK,
        "complete": False,
        "rows": [],
    }
    for case in cases:
        result["rows"].append(measure_case(*case, repeats=repeats))
        result["complete"] = len(result["rows"]) == len(cases)
        # Written after every case: a long run that is stopped keeps what it measured.
        lines = write_markdown(result, result["rows"])
    print("\n".join(lines))

if __name__ == "__main__":
    main()
