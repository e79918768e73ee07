"""Preconditioned conjugate gradients, matrix-free, differentiated implicitly.

:func:`solve` wraps the iteration in ``lax.custom_linear_solve`` (symmetric), so reverse
mode solves the transposed (same) system instead of unrolling the iterations: no
gradient ever passes through the ``while_loop``. The stopping test is
||r|| <= max(rtol ||b||, atol); a zero right-hand side returns zero at once (no 0/0 in
float32 when a cotangent vanishes) and a tiny one is rescaled first.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp


class SolveInfo(NamedTuple):
    """iterations: CG iterations taken; residual: the true ||b - A x|| / max(||b||, tiny)
    recomputed after the loop; converged: residual test met within max_iter."""

    iterations: jax.Array
    residual: jax.Array
    converged: jax.Array


def _dot(a, b):
    return sum(jnp.vdot(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def pcg(matvec, b, precondition, *, rtol, atol, max_iter):
    """Preconditioned CG from x = 0 for A x = b (A symmetric positive (semi-)definite on
    the range of b); ``precondition(r)`` applies an SPD approximation of A^-1. Returns
    ``(x, SolveInfo)``.

    The system is solved for b / max|b| and the answer scaled back, so a tiny right-hand
    side (a vanishing cotangent in float32) neither underflows the dot products nor
    stops at zero iterations with a wrong answer.
    """
    scale = jnp.max(jnp.abs(b))
    scale = jnp.where(scale > 0, scale, 1.0)
    b = b / scale
    b_norm = jnp.sqrt(_dot(b, b))
    tol = jnp.maximum(rtol * b_norm, atol / scale)

    def cond(c):
        _, r, _, _, k = c
        return (jnp.sqrt(_dot(r, r)) > tol) & (k < max_iter)

    def body(c):  # preconditioned at the top, so the last iteration applies no unused one
        x, r, p, rz, k = c
        z = precondition(r)
        rz_new = _dot(r, z)
        beta = jnp.where((k > 0) & (rz > 0), rz_new / jnp.where(rz > 0, rz, 1.0), 0.0)
        p = z + beta * p
        Ap = matvec(p)
        pAp = _dot(p, Ap)
        alpha = jnp.where(pAp > 0, rz_new / jnp.where(pAp > 0, pAp, 1.0), 0.0)
        return x + alpha * p, r - alpha * Ap, p, rz_new, k + 1

    zero = jnp.zeros_like(b)
    start = (zero, b, zero, jnp.zeros((), b.dtype), jnp.int32(0))
    x, r_rec, _, _, k = jax.lax.while_loop(cond, body, start)
    # the true residual; after at most one iteration (x = alpha p) the recursion's is it
    r = jax.lax.cond(k > 1, lambda: b - matvec(x), lambda: r_rec)
    res = jnp.sqrt(_dot(r, r))
    tiny = jnp.finfo(b.dtype).tiny
    rel = jnp.where(b_norm > 0, res / jnp.maximum(b_norm, tiny), res)
    # Met: the recursive residual passed the test and the true one agrees within 10x
    # (round-off makes them part ways near the tolerance; a divergence would not).
    converged = (jnp.sqrt(_dot(r_rec, r_rec)) <= tol) & (res <= 10 * tol)
    return x * scale, SolveInfo(k, rel, converged)


def solve(matvec, b, precondition, *, rtol=1e-10, atol=0.0, max_iter=10000):
    """x = A^-1 b by PCG, differentiable through ``lax.custom_linear_solve``; returns
    ``(x, SolveInfo)`` of the forward solve. The transposed solve of reverse mode stops on
    rtol alone: ``atol`` is in the forward's units (forces), which a cotangent does not
    share (a loose one would stop it at the preconditioner's first guess)."""

    def run(mv, rhs):
        return pcg(mv, rhs, precondition, rtol=rtol, atol=atol, max_iter=max_iter)

    def run_transposed(mv, rhs):
        return pcg(mv, rhs, precondition, rtol=rtol, atol=0.0, max_iter=max_iter)

    return jax.lax.custom_linear_solve(matvec, b, run, run_transposed, symmetric=True, has_aux=True)
