"""Initial guesses from past solutions for a sequence of solves with one matrix.

A linear structure stepped at a fixed dt solves A x_n = b_n with the same A every step,
and the b_n vary smoothly in time. Fischer's projection (Comput. Methods Appl. Mech. Engrg.
163, 1998) keeps an A-orthonormal basis X of the last solutions, with their images AX,
and starts each solve from the A-norm best approximation in its span, x0 = X X^T b, so CG
only has to resolve what is new. The basis restarts from the latest solution when full.
It changes where CG starts, never the answer: the caller solves for x - x0 from the true
residual b - A x0.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Basis(NamedTuple):
    """X (s, ...): A-orthonormal past solutions (unused slots zero); AX (s, ...): their
    images; count: slots in use."""

    X: jax.Array
    AX: jax.Array
    count: jax.Array


def empty(size: int, like) -> Basis:
    """A basis of ``size`` slots for vectors shaped as ``like``."""
    zeros = jnp.zeros((size,) + like.shape, like.dtype)
    return Basis(zeros, zeros, jnp.int32(0))


def _coefficients(V, w):
    return jnp.tensordot(V, w, axes=w.ndim)


def project(B: Basis, b):
    """x0 = X X^T b: the A-norm projection of A^-1 b onto span X."""
    return jnp.tensordot(_coefficients(B.X, b), B.X, axes=1)


def extend(B: Basis, x, Ax) -> Basis:
    """The basis with x added (A-orthogonalised twice, classical Gram-Schmidt; ``Ax`` its
    image); a full basis restarts from x alone; an x already in the span is left out."""
    size = B.X.shape[0]
    full = B.count >= size
    keep = jnp.where(full, 0.0, 1.0).astype(x.dtype)
    X, AX, count = keep * B.X, keep * B.AX, jnp.where(full, 0, B.count)
    w, Aw = x, Ax
    for _ in range(2):
        c = _coefficients(X, Aw)
        w = w - jnp.tensordot(c, X, axes=1)
        Aw = Aw - jnp.tensordot(c, AX, axes=1)
    norm2 = jnp.vdot(w, Aw)
    scale = jnp.vdot(x, Ax)
    useful = norm2 > 1e-12 * scale
    inv = jnp.where(useful, jax.lax.rsqrt(jnp.where(useful, norm2, 1.0)), 0.0)
    slot = jax.nn.one_hot(count, size, dtype=x.dtype).reshape((size,) + (1,) * x.ndim)
    return Basis(X + slot * (inv * w), AX + slot * (inv * Aw), count + useful.astype(jnp.int32))
