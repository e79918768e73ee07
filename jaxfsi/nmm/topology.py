"""The cover's topology as arrays a crack can change inside the compiled step.

A :class:`Topology` holds, with fixed capacities, what a growth event rewrites: for each
manifold-element slot its mathematical triangle, its piece (``WHOLE`` a whole triangle,
``CLIPPED`` a host piece a crack may not cut, 0 / 1 the piece left / right of its cut
line), its physical patches and material, its quadrature points (``per_slot`` points a
slot, two sub-triangles' worth at least, so that a cut rewrites them in place); for each
patch its node. :func:`apply_cut` cuts a whole triangle's element in two (the second piece
in a spare slot) and splits the patches the cut separates (:func:`jaxfsi.nmm.star_components`),
returning, for every patch, the patch its DOFs start from (the field is continuous at the
moment of splitting).

A cut: the paper keeps crack tips on manifold-element boundaries (section 5.3), so a
growth event crosses one triangle of the mathematical cover from edge to edge: the line
cuts it into a triangle and a quadrilateral. :func:`split_triangle` gives both pieces as
two sub-triangles each (fixed shapes; a triangle's second one has zero area), which the
fixed simplex rules of :mod:`.geometry` integrate exactly, so the pieces' quadrature is
rebuilt in the step without a host round trip.
"""

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..errors import CapacityError
from . import elastic, geometry
from .cover import Cover
from .geometry import RULES, cross

WHOLE, CLIPPED = -1, -2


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


class Topology(eqx.Module):
    """Element slots (E): ``element_triangle`` (-1 unused), ``element_piece``,
    ``element_line`` (E, 2, 2) [m], ``element_partner`` (E,) (a cut slot's piece 1, else
    -1), ``element_patches`` (E, 3), ``element_material``;
    ``patch_node`` (P,) (-1 unused); ``points`` (E * per_slot quadrature points, slot e's
    at [e per_slot, (e + 1) per_slot)); the counts in use; ``overflow`` (a cut found no
    spare element or patch) and ``unsupported`` (a cut of an element that is not a whole
    triangle); the mesh (``nodes``, ``triangles``, ``weights``) the cuts need; the uncut
    cover's element count ``cover_elements`` (the spare slots follow: each cut's piece 1
    takes one)."""

    element_triangle: jax.Array
    element_piece: jax.Array
    element_line: jax.Array
    element_partner: jax.Array
    element_patches: jax.Array
    element_material: jax.Array
    patch_node: jax.Array
    points: elastic.Points
    n_elements: jax.Array
    n_patches: jax.Array
    overflow: jax.Array
    unsupported: jax.Array
    nodes: jax.Array
    triangles: jax.Array
    weights: jax.Array
    per_slot: int = eqx.field(static=True)
    degree: int = eqx.field(static=True)
    cover_elements: int = eqx.field(static=True)


def from_cover(cover: Cover, degree: int, spare_elements: int, spare_patches: int) -> Topology:
    """The host cover's topology with room for ``spare_elements`` and ``spare_patches``,
    its quadrature exact to ``degree`` laid out ``per_slot`` points a slot."""
    rule = len(geometry.RULES[degree][1])
    pieces = [[geometry.fan_quadrature(ring, degree) for ring in rings] for rings in cover.element_rings]
    per_slot = max(2 * rule, max(sum(len(w) for _, w in p) for p in pieces))
    n_el, E = cover.n_elements, cover.n_elements + spare_elements
    x = np.zeros((n_el, per_slot, 2))
    w = np.zeros((n_el, per_slot))
    for e, parts in enumerate(pieces):
        xs = np.concatenate([p for p, _ in parts])
        ws = np.concatenate([q for _, q in parts])
        x[e, :len(ws)], w[e, :len(ws)] = xs, ws
    triangle = np.concatenate([cover.element_triangle, -np.ones(spare_elements, np.int64)])
    patches = np.concatenate([cover.element_patches, np.zeros((spare_elements, 3), np.int64)])
    material = np.concatenate([cover.element_material, np.zeros(spare_elements, np.int64)])
    real = elastic.points(cover, x[:n_el].reshape(-1, 2), np.repeat(np.arange(n_el), per_slot),
                          w[:n_el].reshape(-1))
    points = elastic.spare_points(real, n_el, spare_elements, per_slot)
    corners = cover.mesh.nodes[cover.mesh.triangles[cover.element_triangle]]  # (ne, 3, 2)
    full = 0.5 * np.abs(geometry.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))
    whole = np.abs(cover.element_area() - full) <= 1e-12 * full
    counts = np.bincount(cover.element_triangle, minlength=len(cover.mesh.triangles))
    whole &= counts[cover.element_triangle] == 1
    piece = np.concatenate([np.where(whole, WHOLE, CLIPPED), np.full(spare_elements, WHOLE)])
    patch_node = np.concatenate([cover.patch_node, -np.ones(spare_patches, np.int64)])
    dtype = jnp.result_type(float)
    return Topology(
        jnp.asarray(triangle, jnp.int32), jnp.asarray(piece, jnp.int32), jnp.zeros((E, 2, 2), dtype),
        jnp.full(E, -1, jnp.int32), jnp.asarray(patches, jnp.int32), jnp.asarray(material, jnp.int32),
        jnp.asarray(patch_node, jnp.int32),
        points, jnp.int32(n_el), jnp.int32(cover.n_patches), jnp.zeros((), bool), jnp.zeros((), bool),
        jnp.asarray(cover.mesh.nodes, dtype), jnp.asarray(cover.mesh.triangles, jnp.int32),
        jnp.asarray(cover.weights, dtype), per_slot, degree, n_el)


def _slot_points(topo: Topology, triangle, sub, patches, material, element):
    """The ``per_slot`` points of one piece (two sub-triangles (2, 3, 2)) of ``triangle``."""
    x, w = sub_triangle_points(sub, topo.degree)
    x, w = x.reshape(-1, 2), w.reshape(-1)
    pad = topo.per_slot - w.shape[0]
    x = jnp.concatenate([x, jnp.zeros((pad, 2), x.dtype)])
    w = jnp.concatenate([w, jnp.zeros((pad,), w.dtype)])
    corners = topo.nodes[topo.triangles[triangle]]
    return elastic.points_in_triangle(topo.weights[triangle], corners, patches, material, element, x, w)


def _write_slot(points: elastic.Points, slot_points: elastic.Points, slot, per_slot, do):
    start = slot * per_slot

    def write(a, b):
        old = jax.lax.dynamic_slice_in_dim(a, start, per_slot)
        return jax.lax.dynamic_update_slice_in_dim(a, jnp.where(do, b.astype(a.dtype), old), start, 0)

    return jax.tree.map(write, points, slot_points)


def _pieces_points(topo: Topology, t, p, q, patches, material, element, second, do):
    """The quadrature points with the two pieces of triangle ``t`` cut along p -> q
    written into the slots ``element`` (piece 0) and ``second`` (piece 1) where ``do``."""
    subs = split_triangle(topo.nodes[topo.triangles[t]], p, q)
    points = _write_slot(topo.points, _slot_points(topo, t, subs[0], patches, material, element), element,
                         topo.per_slot, do)
    piece = _slot_points(topo, t, subs[1], patches, material, second)
    return _write_slot(points, piece, second, topo.per_slot, do)


def apply_cut(topo: Topology, element, p, q, when=True, max_pieces: int = 16):
    """Cut ``element`` (a whole triangle's) along the line p -> q (2,) [m] that crosses it:
    piece 0 (left) stays in its slot, piece 1 takes the next spare one, and each of the
    triangle's nodes whose star the cut separates gets a patch from the spare capacity
    for the pieces away from its first element; nothing where ``when`` is False (traced).
    Returns ``(topology, source)``: source (P,) the patch each patch's DOFs start from
    (itself, or the patch it split from)."""
    E = topo.element_triangle.shape[0]
    P = topo.patch_node.shape[0]
    t = topo.element_triangle[element]
    when = jnp.asarray(when)
    cuttable = (topo.element_piece[element] == WHOLE) & (t >= 0)
    second = topo.n_elements
    do = when & cuttable & (second < E)
    slot2 = jnp.where(do, second, E)  # out of range: dropped
    line = jnp.stack([p, q])
    patches, material = topo.element_patches[element], topo.element_material[element]
    piece = topo.element_piece.at[element].set(jnp.where(do, 0, topo.element_piece[element]))
    piece = piece.at[slot2].set(1, mode="drop")
    lines = topo.element_line.at[element].set(jnp.where(do, line, topo.element_line[element]))
    lines = lines.at[slot2].set(line, mode="drop")
    partner = topo.element_partner.at[element].set(jnp.where(do, second, topo.element_partner[element]))
    triangle = topo.element_triangle.at[slot2].set(t, mode="drop")
    element_patches = topo.element_patches.at[slot2].set(patches, mode="drop")
    element_material = topo.element_material.at[slot2].set(material, mode="drop")
    points = _pieces_points(topo, t, p, q, patches, material, element, jnp.minimum(second, E - 1), do)
    n_patches = topo.n_patches
    source = jnp.arange(P, dtype=jnp.int32)
    patch_node = topo.patch_node
    overflow = topo.overflow | (when & cuttable & (second >= E))
    for k in range(3):  # the triangle's nodes, in order (deterministic)
        node = topo.triangles[t, k]
        members, label, fits = star_components(node, topo.nodes, topo.triangles, triangle, lines, piece,
                                                   max_pieces)
        overflow = overflow | (do & ~fits)
        valid = members >= 0
        m = jnp.maximum(members, 0)
        corner = jnp.argmax(topo.triangles[triangle[m]] == node, axis=1)
        current = element_patches[m, corner]  # (K,)
        root = valid & (label == jnp.arange(max_pieces))
        # a component needs a new patch where an earlier component holds the same one
        earlier = jnp.arange(max_pieces)[None, :] < jnp.arange(max_pieces)[:, None]
        collide = root & jnp.any(earlier & root[None, :] & (current[None, :] == current[:, None]), axis=1)
        rank = jnp.cumsum(collide) - 1
        new_id = jnp.where(collide, n_patches + rank, current).astype(jnp.int32)  # per root
        room = n_patches + jnp.sum(collide) <= P
        give = do & room
        overflow = overflow | (do & ~room)
        mine = new_id[jnp.minimum(label, max_pieces - 1)]  # each member's component's patch
        changed = give & valid & collide[jnp.minimum(label, max_pieces - 1)]
        rows = jnp.where(changed, m, E)
        element_patches = element_patches.at[rows, corner].set(mine, mode="drop")
        targets = jnp.where(give & collide, new_id, P)
        source = source.at[targets].set(current, mode="drop")
        patch_node = patch_node.at[targets].set(node, mode="drop")
        n_patches = n_patches + jnp.where(give, jnp.sum(collide), 0).astype(n_patches.dtype)
    # the quadrature's patch indices follow the elements'
    slot_of_point = topo.points.element
    points = eqx.tree_at(lambda P_: P_.patches, points, element_patches[slot_of_point])
    return Topology(triangle, piece, lines, partner, element_patches, element_material, patch_node, points,
                    topo.n_elements + do.astype(topo.n_elements.dtype), n_patches, overflow,
                    topo.unsupported | (when & ~cuttable), topo.nodes, topo.triangles, topo.weights,
                    topo.per_slot, topo.degree, topo.cover_elements), source


def check(topo: Topology, spare_elements: int, spare_patches: int) -> None:
    """Raise on the host if a cut found no spare element slot or patch (``overflow``), naming
    the capacities the scene was given."""
    if bool(topo.overflow):
        raise CapacityError(f"spare_elements={spare_elements} or spare_patches={spare_patches} is too small "
                            f"for the cracks' cuts: rerun with twice as many")


def positions(topo: Topology, P: elastic.Points):
    """Positions (n, 2) [m] of points in the topology's elements."""
    return P.rel[:, 0] + topo.nodes[topo.triangles[jnp.maximum(topo.element_triangle[P.element], 0), 0]]


def relocate(topo: Topology, P: elastic.Points) -> elastic.Points:
    """Points located on the host in the uncut cover (a load, a probe, a virtual particle's
    foot) moved into the pieces the step's cuts have made: into its slot's piece 1 where
    the point lies right of the cut line, and their patches the elements' current ones."""
    slot = P.element
    partner, line = topo.element_partner[slot], topo.element_line[slot]
    right = side(line, positions(topo, P)) < 0
    slot = jnp.where((partner >= 0) & right, partner, slot).astype(P.element.dtype)
    return eqx.tree_at(lambda p: (p.patches, p.element), P, (topo.element_patches[slot], slot))


class Chords(NamedTuple):
    """Points on the cut line of every spare slot (K of them), ``m`` a slot: ``sides`` the
    two pieces' :class:`~.elastic.Points` (piece 0 then piece 1, each (K, m)), ``x``
    (K, m, 2) [m] their positions, unit ``normal`` (K, 2) from piece 0 to piece 1 and
    ``tangent`` (K, 2) along the line, ``length`` (K,) [m] of the chord through the
    triangle (0 where the slot holds no cut), ``material`` (K,) and the triangle's size
    ``h`` = sqrt(2 area) (K,) [m]."""

    sides: tuple
    x: jax.Array
    normal: jax.Array
    tangent: jax.Array
    length: jax.Array
    material: jax.Array
    h: jax.Array


def _chord(weights, p, q):
    """The parameters s0 <= s1 of the line p + s (q - p) inside the triangle whose
    barycentric functions are ``weights`` (3, 3) (s0 = s1 where it misses it)."""
    a = weights[:, 0] + weights[:, 1:] @ p
    b = weights[:, 1:] @ (q - p)
    safe = jnp.where(b == 0, 1.0, b)
    lo = jnp.max(jnp.where(b > 0, -a / safe, -jnp.inf))
    hi = jnp.min(jnp.where(b < 0, -a / safe, jnp.inf))
    return lo, jnp.maximum(lo, hi)


def chords(topo: Topology, sample) -> Chords:
    """The cut chord of every spare slot's element (traced; fixed size), sampled by
    ``sample(length) -> (s (m,), weight (m,))``: points at the fractions s of the chord,
    each carrying weight times the chord's length [m] as its quadrature weight (the crack
    faces' contact points, their virtual particles)."""
    E = topo.element_triangle.shape[0]
    # piece 0 of each piece 1 (the slot whose partner it is)
    owner = jnp.full(E, -1, jnp.int32).at[jnp.where(topo.element_partner >= 0, topo.element_partner, E)].set(
        jnp.arange(E, dtype=jnp.int32), mode="drop")

    def one(slot):
        first = owner[slot]
        is_cut = (first >= 0) & (topo.element_triangle[slot] >= 0)
        e = jnp.maximum(first, 0)
        tri = jnp.maximum(topo.element_triangle[slot], 0)
        weights, corners = topo.weights[tri], topo.nodes[topo.triangles[tri]]
        p, q = topo.element_line[slot, 0], topo.element_line[slot, 1]
        lo, hi = _chord(weights, p, q)
        lo, hi = jnp.where(is_cut, lo, 0.0), jnp.where(is_cut, hi, 0.0)  # a slot not cut has no line
        d = q - p
        line_length = jnp.sqrt(jnp.sum(d * d))
        t = d / jnp.where(line_length > 0, line_length, 1.0)
        length = (hi - lo) * line_length
        s, weight = sample(length)
        x = p + (lo + (hi - lo) * s)[:, None] * d
        w = length * weight
        mat = topo.element_material[slot]
        side0 = elastic.points_in_triangle(weights, corners, topo.element_patches[e], mat, e, x, w)
        side1 = elastic.points_in_triangle(weights, corners, topo.element_patches[slot], mat, slot, x, w)
        area = 0.5 * jnp.abs(geometry.cross(corners[1] - corners[0], corners[2] - corners[0]))
        return (side0, side1), x, jnp.stack([t[1], -t[0]]), t, length, mat, jnp.sqrt(2.0 * area)

    return Chords(*jax.vmap(one)(jnp.arange(topo.cover_elements, E)))
