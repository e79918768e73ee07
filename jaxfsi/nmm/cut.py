"""A manifold element cut in two inside the compiled step (crack growth, issue 6).

The paper keeps crack tips on manifold-element boundaries (section 5.3), so a growth event
crosses one triangle of the mathematical cover from edge to edge: the line cuts it into a
triangle and a quadrilateral. :func:`split_triangle` gives both pieces as two sub-triangles
each (fixed shapes; a triangle's second one has zero area), which the fixed simplex rules
of :mod:`.geometry` integrate exactly, so the pieces' quadrature is rebuilt in the step
without a host round trip.
"""

import jax
import jax.numpy as jnp

from .geometry import RULES, cross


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
    area = 0.5 * cross(sub[..., 1, :] - sub[..., 0, :], sub[..., 2, :] - sub[..., 0, :])
    return x, area[..., None] * weights


def side(line, x):
    """> 0 left of the line p -> q (line (..., 2, 2)), < 0 right."""
    p, q = line[..., 0, :], line[..., 1, :]
    return cross(q - p, x - p)


def _crossing(line, a, b):
    """Where the line (2, 2) crosses the segment a-b: the fraction t in (0, 1), or -1."""
    p, q = line[0], line[1]
    d, e = q - p, b - a
    denom = cross(d, e)
    t = cross(p - a, d) / jnp.where(denom == 0, 1.0, denom)
    return jnp.where((denom != 0) & (t > 1e-12) & (t < 1 - 1e-12), t, -1.0)


def star_components(node, nodes, triangles, element_triangle, element_line, element_piece, max_pieces):
    """The connected pieces of node ``node``'s star, its physical patches after cuts.

    Manifold elements: ``element_triangle`` (E,) (-1: an unused slot), ``element_piece``
    (E,) -1 for a whole triangle, else 0 / 1 for the piece left / right of its cut line
    ``element_line`` (E, 2, 2). Two pieces of the star are connected when their triangles
    share an edge at the node and a part of that edge off the cut (its part on either side
    of a crossing, tested at its midpoint) borders both: the pieces of one cut triangle
    are not, so a patch is split only where a crack crosses its whole star, and a tip's
    patch stays whole. Returns ``(members (max_pieces,), label (max_pieces,), fits)``: the
    elements of the star (-1 padding), for each the smallest member index of its
    component, and whether the star had at most ``max_pieces`` pieces (else the answer is
    wrong and the caller must report it)."""
    tri_nodes = jnp.where(element_triangle[:, None] >= 0, triangles[jnp.maximum(element_triangle, 0)], -1)
    in_star = jnp.any(tri_nodes == node, axis=1)
    members = jnp.nonzero(in_star, size=max_pieces, fill_value=-1)[0]
    fits = jnp.sum(in_star) <= max_pieces
    valid = members >= 0
    m = jnp.maximum(members, 0)
    corners = tri_nodes[m]  # (K, 3)
    line, piece = element_line[m], element_piece[m]
    # the other node shared by each pair's triangles (an edge at the node), or -1
    shared = (corners[:, None, :, None] == corners[None, :, None, :]) & (corners[:, None, :, None] != node)
    has_edge = jnp.any(shared, axis=(2, 3))
    other = jnp.max(jnp.where(jnp.any(shared, axis=3), corners[:, None, :], -1), axis=2)  # (K, K)
    a, b = nodes[node], nodes[jnp.maximum(other, 0)]  # the edge node -> other
    t_i = jax.vmap(jax.vmap(_crossing, (None, None, 0)), (0, None, 0))(line, a, b)
    t_j = jnp.swapaxes(t_i, 0, 1)
    cut_i, cut_j = piece[:, None] >= 0, piece[None, :] >= 0
    t = jnp.where(cut_i & (t_i > 0), t_i, jnp.where(cut_j & (t_j > 0), t_j, 0.5))
    mids = jnp.stack([0.5 * t, 0.5 * (1 + t)], axis=-1)  # (K, K, 2): the parts' midpoints
    x = a + mids[..., None] * (b - a)[:, :, None, :]  # (K, K, 2, 2)

    def borders(line, piece, x):  # does the piece border the edge part around x?
        s = side(line[:, None, None], x)
        return jnp.where(piece[:, None, None] < 0, True,
                         jnp.where(piece[:, None, None] == 0, s >= 0, s <= 0))

    bi = borders(line, piece, x)
    bj = jnp.swapaxes(borders(line, piece, jnp.swapaxes(x, 0, 1)), 0, 1)
    different = element_triangle[m][:, None] != element_triangle[m][None, :]
    adjacent = valid[:, None] & valid[None, :] & different & has_edge & jnp.any(bi & bj, axis=-1)
    index = jnp.arange(max_pieces)
    label = jnp.where(valid, index, max_pieces)

    def sweep(label, _):
        neighbour = jnp.min(jnp.where(adjacent, label[None, :], max_pieces), axis=1)
        return jnp.minimum(label, neighbour), None

    label, _ = jax.lax.scan(sweep, label, None, length=max_pieces)
    return members, label, fits
