"""A manifold element cut in two inside the compiled step (crack growth, issue 6).

The paper keeps crack tips on manifold-element boundaries (section 5.3), so a growth event
crosses one triangle of the mathematical cover from edge to edge: the line cuts it into a
triangle and a quadrilateral. :func:`split_triangle` gives both pieces as two sub-triangles
each (fixed shapes; a triangle's second one has zero area), which the fixed simplex rules
of :mod:`.geometry` integrate exactly, so the pieces' quadrature is rebuilt in the step
without a host round trip.
"""

import jax.numpy as jnp

from .geometry import RULES


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _clip(tri, p, normal):
    """The part of the triangle (3, 2) where (x - p) . normal >= 0, as up to four vertices
    (4, 2) in order and their count (Sutherland-Hodgman with fixed shapes)."""
    s = (tri - p) @ normal
    nxt = jnp.roll(tri, -1, axis=0)
    s_next = jnp.roll(s, -1)
    keep = s >= 0
    crossing = keep != (s_next >= 0)
    frac = s / jnp.where(crossing, s - s_next, 1.0)
    hit = tri + frac[:, None] * (nxt - tri)
    # candidates in boundary order: vertex k (if kept), then edge k's crossing (if any)
    cand = jnp.stack([tri, hit], axis=1).reshape(6, 2)
    valid = jnp.stack([keep, crossing], axis=1).reshape(6)
    order = jnp.argsort(~valid, stable=True)  # the valid ones first, in boundary order
    count = jnp.sum(valid)
    return cand[order][:4], count


def _fan(poly, count):
    """Two sub-triangles (2, 3, 2) of the fan (v0, v1, v2), (v0, v2, v3); the second
    collapsed onto v0 (zero area) when the piece has three vertices, both when fewer."""
    v0 = poly[0]
    first = jnp.stack([v0, poly[1], poly[2]])
    second = jnp.stack([v0, poly[2], poly[3]])
    first = jnp.where(count >= 3, first, v0)
    second = jnp.where(count >= 4, second, v0)
    return jnp.stack([first, second])


def split_triangle(tri, p, q):
    """The two pieces (2, 2, 3, 2) of the triangle ``tri`` (3, 2) [m] on either side of the
    line through p and q (2,): piece 0 left of p -> q, piece 1 right, each as two
    sub-triangles (counter-clockwise like ``tri``; unused ones of zero area)."""
    d = q - p
    left = jnp.stack([-d[1], d[0]])
    pieces = [_fan(*_clip(tri, p, n)) for n in (left, -left)]
    return jnp.stack(pieces)


def sub_triangle_points(sub, degree):
    """Quadrature points (..., n, 2) [m] and weights (..., n) [m^2] of the symmetric rule
    exact to ``degree`` on each sub-triangle (..., 3, 2)."""
    bary, weights = RULES[degree]
    bary, weights = jnp.asarray(bary, sub.dtype), jnp.asarray(weights, sub.dtype)
    x = jnp.einsum("qk,...kc->...qc", bary, sub)
    area = 0.5 * _cross(sub[..., 1, :] - sub[..., 0, :], sub[..., 2, :] - sub[..., 0, :])
    return x, area[..., None] * weights
