"""Mathematical and physical covers, manifold elements (paper §3, Figs. 2-4).

The mathematical cover is a triangle mesh over the body's region; the mathematical patch
of node n is the star of n and its weight function the linear shape function of n. The
body (polygons, with holes) and its cracks (polylines) cut the mesh into *manifold
elements*: the pieces of each triangle inside the body, split by every crack segment that
crosses the triangle. A *physical patch* is one connected piece of a mathematical patch:
pieces of the star of n that touch across an edge at n (off the body's boundary and off
the cracks) share it. A crack that ends inside a triangle leaves that triangle whole, so
the tip's patches stay whole (paper Fig. 3, patch P1).

All of this is host-side preprocessing (numpy); :class:`Cover` holds the result as fixed
arrays, with the element quadrature (simplex integration, :mod:`.geometry`) ready for
the compiled step.
"""

import dataclasses

import numpy as np

from ..geometry import distance_to_polyline, inside_polygon
from . import geometry


@dataclasses.dataclass(frozen=True, eq=False)
class Mesh:
    """A triangular mathematical cover: nodes (n, 2) [m], triangles (m, 3) counter-clockwise."""

    nodes: np.ndarray
    triangles: np.ndarray

    def __post_init__(self):
        nodes = np.asarray(self.nodes, np.float64)
        tri = np.asarray(self.triangles)
        if nodes.ndim != 2 or nodes.shape[1] != 2 or len(nodes) < 3:
            raise ValueError(f"mesh nodes must have shape (n >= 3, 2), got {nodes.shape}")
        if tri.ndim != 2 or tri.shape[1] != 3 or len(tri) == 0:
            raise ValueError(f"mesh triangles must have shape (m >= 1, 3), got {tri.shape}")
        if not np.issubdtype(tri.dtype, np.integer) or tri.min() < 0 or tri.max() >= len(nodes):
            raise ValueError("mesh triangles must index the nodes")
        a, b, c = nodes[tri[:, 0]], nodes[tri[:, 1]], nodes[tri[:, 2]]
        area = 0.5 * geometry.cross(b - a, c - a)
        scale = np.max(np.ptp(nodes, axis=0)) ** 2
        small = np.abs(area) <= 1e-12 * scale
        if np.any(small):
            k = int(np.argmax(small))
            raise ValueError(f"mesh triangle {k} {tri[k].tolist()} is degenerate (area {area[k]:.3g} m^2)")
        if np.any(area < 0):
            k = int(np.argmax(area < 0))
            raise ValueError(f"mesh triangle {k} {tri[k].tolist()} is inverted (clockwise)")
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "triangles", tri.astype(np.int64))

    def crossings(self, a, b):
        """The sorted arc-length fractions in [0, 1] of the segment a-b (2,) [m] at its ends
        and where it crosses the mesh's edges (to round-off, 1e-12: none at an end, one at a
        node): between two of them it lies in one triangle."""
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        p, q = self.nodes[self.triangles], self.nodes[np.roll(self.triangles, -1, axis=1)]
        r, s = b - a, q - p
        den = geometry.cross(r, s)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = geometry.cross(p - a, s) / den
            v = geometry.cross(p - a, r) / den
        hit = (np.abs(den) > 1e-12 * np.sqrt(np.sum(s * s, axis=-1)) * np.linalg.norm(r))
        hit &= (t > 1e-12) & (t < 1 - 1e-12) & (v >= 0) & (v <= 1)
        t = np.unique(np.concatenate([[0.0, 1.0], t[hit]]))
        return t[np.concatenate([[True], np.diff(t) > 1e-12])]  # a crossing at a node counted once


def structured_mesh(lower, upper, size, *, origin=(0.0, 0.0)) -> Mesh:
    """Right triangles of side ``size`` [m] on the grid ``origin + (i, j) size``, covering
    the box [lower, upper] (each grid square split along its rising diagonal)."""
    if not size > 0:
        raise ValueError(f"mesh_size must be positive, got {size}")
    lower, upper, origin = (np.asarray(v, np.float64) for v in (lower, upper, origin))
    first = np.floor((lower - origin) / size + 1e-9)
    last = np.ceil((upper - origin) / size - 1e-9)
    nx, ny = (last - first).astype(int) + 1
    gx = origin[0] + (first[0] + np.arange(nx)) * size
    gy = origin[1] + (first[1] + np.arange(ny)) * size
    X, Y = np.meshgrid(gx, gy, indexing="xy")
    nodes = np.stack([X.ravel(), Y.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="xy")
    n00 = (j * nx + i).ravel()
    n10, n01, n11 = n00 + 1, n00 + nx, n00 + nx + 1
    tri = np.concatenate([np.stack([n00, n10, n11], 1), np.stack([n00, n11, n01], 1)])
    return Mesh(nodes, tri)


def _ring(poly, name, ccw):
    poly = np.asarray(poly, np.float64)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
        raise ValueError(f"{name} must be a polygon of shape (m >= 3, 2), got {poly.shape}")
    if not geometry.is_simple(poly):
        raise ValueError(f"{name} is self-intersecting or has a repeated vertex")
    if (geometry.signed_area(poly) > 0) != ccw:
        poly = poly[::-1]
    return poly


@dataclasses.dataclass(frozen=True, eq=False)
class Cover:
    """The physical cover and its manifold elements (host arrays).

    element_triangle (ne,): the mesh triangle of each manifold element; element_patches
    (ne, 3): the physical patch of each of its three nodes; element_rings: per element, a
    list of signed rings (counter-clockwise material, clockwise holes); element_material
    (ne,); patch_node (np,): the mesh node of each physical patch; weights (m, 3, 3): the
    weight functions of each triangle, w_k(x) = weights[t, k] . (1, x, y).
    """

    mesh: Mesh
    element_triangle: np.ndarray
    element_patches: np.ndarray
    element_rings: tuple
    element_material: np.ndarray
    patch_node: np.ndarray
    weights: np.ndarray
    cracks: tuple

    @property
    def n_patches(self) -> int:
        return len(self.patch_node)

    @property
    def n_elements(self) -> int:
        return len(self.element_triangle)

    def element_area(self):
        return np.array([sum(geometry.signed_area(r) for r in rings) for rings in self.element_rings])

    def quadrature(self, degree):
        """Points (nq, 2), weights (nq,) [m^2] and element (nq,) of the simplex
        integration over every manifold element, exact to ``degree``."""
        pts, wts, elem = [], [], []
        for e, rings in enumerate(self.element_rings):
            for ring in rings:
                p, w = geometry.fan_quadrature(ring, degree)
                pts.append(p)
                wts.append(w)
                elem.append(np.full(len(w), e))
        return np.concatenate(pts), np.concatenate(wts), np.concatenate(elem)

    def _nearest_elements(self, points, tol):
        """Per point (n, 2): the manifold element nearest to holding it and how far
        outside it the point lies [m] (0: inside or on its boundary; inf: no candidate)."""
        points = np.asarray(points, np.float64).reshape(-1, 2)
        lam = _barycentric(self.weights, points)  # (n, m, 3)
        best = np.full(len(points), -1, np.int64)
        best_d = np.full(len(points), np.inf)
        by_triangle = {}
        for e, t in enumerate(self.element_triangle):
            by_triangle.setdefault(int(t), []).append(e)
        for i, x in enumerate(points):
            for t in np.nonzero(np.all(lam[i] >= -tol, axis=1))[0]:
                for e in by_triangle.get(int(t), []):
                    d = _distance_outside(self.element_rings[e], x)
                    if d < best_d[i]:
                        best[i], best_d[i] = e, d
        return points, best, best_d

    def contains(self, points, tol=1e-9):
        """Mask (n,) of the points inside the body or on its boundary (within ``tol``
        times the mesh scale)."""
        _, _, dist = self._nearest_elements(points, tol)
        return dist <= tol * np.max(np.ptp(self.mesh.nodes, axis=0))

    def boundary_edges(self):
        """The edges (k, 2, 2) [m] of the body's boundary, crack faces included: the ring
        edges of the manifold elements that no other element shares."""
        edges = np.concatenate([geometry.material_edges(rings) for rings in self.element_rings])
        scale = np.max(np.ptp(self.mesh.nodes, axis=0))
        key = np.round(edges / (1e-9 * scale)).astype(np.int64)
        forward = {tuple(k.ravel()) for k in key}
        shared = np.array([tuple(k[::-1].ravel()) in forward for k in key], bool)
        middle = 0.5 * (edges[:, 0] + edges[:, 1])
        for crack in self.cracks:  # the two faces of a crack share their edges, yet bound the body
            shared &= distance_to_polyline(middle, crack)[0] > 1e-9 * scale
        return edges[~shared]

    def thickness(self, points, directions, tol=1e-9):
        """Distance [m] from each boundary point (n, 2) along its unit direction (n, 2) into
        the body to where the ray leaves it (the body's thickness behind the point); inf
        where the ray never leaves."""
        edges = self.boundary_edges()
        a, e = edges[None, :, 0], edges[None, :, 1] - edges[None, :, 0]
        p, d = np.asarray(points, np.float64)[:, None], np.asarray(directions, np.float64)[:, None]
        denom = geometry.cross(d, e)
        ok = np.abs(denom) > 1e-300
        denom = np.where(ok, denom, 1.0)
        t = geometry.cross(a - p, e) / denom
        s = geometry.cross(a - p, d) / denom
        eps = tol * np.max(np.ptp(self.mesh.nodes, axis=0))
        hit = ok & (t > eps) & (s >= -tol) & (s <= 1 + tol)
        return np.min(np.where(hit, t, np.inf), axis=1)

    def locate(self, points, tol=1e-9):
        """The manifold element holding each point (n, 2) (on its boundary counts, within
        ``tol`` times the mesh scale); a point outside the body raises."""
        points, best, dist = self._nearest_elements(points, tol)
        outside = dist > tol * np.max(np.ptp(self.mesh.nodes, axis=0))
        if np.any(outside):
            raise ValueError(f"point {points[np.argmax(outside)].tolist()} lies outside the body")
        return best


def _barycentric(weights, points):
    basis = np.concatenate([np.ones((len(points), 1)), points], axis=1)
    return np.einsum("mkc,nc->nmk", weights, basis)


def _winding(rings, x):
    """Signed winding number of ``rings`` around x: 1 inside material, 0 outside."""
    total = 0.0
    for ring in rings:
        a = ring - x
        b = np.roll(a, -1, axis=0)
        total += np.sum(np.arctan2(geometry.cross(a, b), np.sum(a * b, axis=1)))
    return total / (2 * np.pi)


def _distance_outside(rings, x):
    if _winding(rings, x) > 0.5:
        return 0.0
    edges = geometry.material_edges(rings)
    if len(edges) == 0:
        return np.inf
    a, ab = edges[:, 0], edges[:, 1] - edges[:, 0]
    t = np.clip(np.sum((x - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - x, axis=1)))


class _UnionFind:
    def __init__(self, n):
        self.parent = np.arange(n)

    def find(self, i):
        root = i
        while self.parent[root] != root:
            root = self.parent[root]
        while self.parent[i] != root:
            self.parent[i], i = root, self.parent[i]
        return root

    def union(self, i, j):
        ri, rj = self.find(i), self.find(j)
        if ri != rj:
            self.parent[max(ri, rj)] = min(ri, rj)


def _split_by_cracks(rings, tri_xy, crack_segments, tol):
    """The pieces of one triangle's material after every crack segment that crosses the
    triangle completely (a segment ending inside it cuts nothing: a tip element)."""
    pieces = [rings]
    for p, q in crack_segments:
        lam_p = _inside_triangle(tri_xy, p, tol)
        lam_q = _inside_triangle(tri_xy, q, tol)
        if lam_p or lam_q:
            continue
        if len(geometry.segment_polygon_crossings(p, q, tri_xy)) < 2:
            continue
        normal = np.array([p[1] - q[1], q[0] - p[0]])
        new = []
        for piece in pieces:
            for side in (normal, -normal):
                part = [geometry.clip_halfplane(r, p, side) for r in piece]
                part = [r for r in part if len(r) >= 3 and abs(geometry.signed_area(r)) > 0]
                if part and sum(geometry.signed_area(r) for r in part) > tol * _area(tri_xy):
                    new.append(part)
        pieces = new
    return pieces


def _area(poly):
    return abs(geometry.signed_area(poly))


def _inside_triangle(tri_xy, x, tol):
    """Strictly inside the triangle (beyond ``tol`` times its size from its edges)."""
    a, b, c = tri_xy
    size = np.sqrt(_area(tri_xy))
    for u, v in ((a, b), (b, c), (c, a)):
        e = v - u
        if geometry.cross(e, x - u) / np.linalg.norm(e) <= tol * size:
            return False
    return True


def _outlines(body, holes, cracks, materials):
    """The body's outer rings (counter-clockwise), its holes' (clockwise), a material
    index per body polygon and the crack polylines, checked."""
    if isinstance(body, np.ndarray) and body.ndim == 2:
        body = [body]
    outers = [_ring(p, f"body polygon {k}", ccw=True) for k, p in enumerate(body)]
    if not outers:
        raise ValueError("the body needs at least one polygon")
    inner = [_ring(p, f"hole {k}", ccw=False) for k, p in enumerate(holes)]
    materials = np.zeros(len(outers), np.int64) if materials is None else np.asarray(materials, np.int64)
    if materials.shape != (len(outers),):
        raise ValueError(f"materials must give one index per body polygon ({len(outers)})")
    crack_lines = []
    for k, c in enumerate(cracks):
        c = np.asarray(c, np.float64)
        if c.ndim != 2 or c.shape[1] != 2 or len(c) < 2:
            raise ValueError(f"crack {k} must be a polyline of shape (k >= 2, 2), got {c.shape}")
        crack_lines.append(c)
    return outers, inner, materials, crack_lines


def _near_and_owner(xy, outers, inner, segments):
    """Per mesh triangle (xy (m, 3, 2)): whether its bounding box meets an edge of the body,
    a hole or a crack (it is clipped), and the body polygon its centroid lies in (-1: none)."""
    edges = [(r[i], r[(i + 1) % len(r)]) for r in outers + inner for i in range(len(r))] + segments
    e_lo = np.array([np.minimum(a, b) for a, b in edges])
    e_hi = np.array([np.maximum(a, b) for a, b in edges])
    t_lo, t_hi = xy.min(axis=1), xy.max(axis=1)
    near = np.any(np.all((t_lo[:, None] <= e_hi[None]) & (e_lo[None] <= t_hi[:, None]), axis=2), axis=1)
    centroid = xy.mean(axis=1)
    owner = np.full(len(xy), -1)
    for k, ring in enumerate(outers):
        owner[inside_polygon(centroid, ring) & (owner < 0)] = k
    for ring in inner:
        owner[inside_polygon(centroid, ring)] = -1
    return near, owner


def build_cover(mesh: Mesh, body, *, holes=(), cracks=(), materials=None, tol=1e-9) -> Cover:
    """Cut ``mesh`` by the body polygons (outer boundaries), ``holes`` and ``cracks``.

    Args:
      body: a polygon (m, 2) [m] or a list of them (disjoint), in any orientation.
      holes: polygons removed from the body.
      cracks: polylines (k >= 2, 2) [m]; a polyline's interior vertices must not lie
        inside a mesh triangle (only its tips may).
      materials: per body polygon, its material index (default 0 for all).
    """
    outers, inner, materials, crack_lines = _outlines(body, holes, cracks, materials)
    nodes, tri = mesh.nodes, mesh.triangles
    xy = nodes[tri]  # (m, 3, 2)
    basis = np.concatenate([np.ones((len(tri), 3, 1)), xy], axis=2)
    weights = np.transpose(np.linalg.inv(basis), (0, 2, 1))  # w_k = weights[t, k] . (1, x, y)

    for c in crack_lines:
        for v in c[1:-1]:
            lam = _barycentric(weights, v[None])[0]
            if np.any(np.all(lam > tol, axis=1)):
                raise ValueError(f"crack vertex {v.tolist()} lies inside a mesh triangle; only a "
                                 "crack's tips may (put interior vertices on mesh edges)")
    segments = [(c[i], c[i + 1]) for c in crack_lines for i in range(len(c) - 1)]

    # Triangles near a boundary or crack edge are clipped; the rest are whole or empty.
    t_lo, t_hi = xy.min(axis=1), xy.max(axis=1)
    near, owner = _near_and_owner(xy, outers, inner, segments)

    element_triangle, element_rings, element_material, whole = [], [], [], []
    body_area = sum(geometry.signed_area(r) for r in outers + inner)
    for t in range(len(tri)):
        if not near[t]:
            if owner[t] >= 0:
                element_triangle.append(t)
                element_rings.append([xy[t]])
                element_material.append(materials[owner[t]])
                whole.append(True)
            continue
        for k, ring in enumerate(outers):
            rings = [geometry.clip_convex(r, xy[t]) for r in [ring] + inner]
            rings = [r for r in rings if len(r) >= 3 and abs(geometry.signed_area(r)) > 0]
            if sum(geometry.signed_area(r) for r in rings) <= tol * _area(xy[t]):
                continue
            near_segments = [s for s in segments if np.all(np.minimum(*s) <= t_hi[t])
                             and np.all(np.maximum(*s) >= t_lo[t])]
            for piece in _split_by_cracks(rings, xy[t], near_segments, tol):
                element_triangle.append(t)
                element_rings.append(piece)
                element_material.append(materials[k])
                whole.append(False)
    covered = sum(sum(geometry.signed_area(r) for r in rings) for rings in element_rings)
    if abs(covered - body_area) > 1e-9 * abs(body_area) + 1e-12:
        raise ValueError(f"the mesh does not cover the body: it covers {covered:.6g} of "
                         f"{body_area:.6g} m^2")
    element_triangle = np.array(element_triangle, np.int64)
    patches = _physical_patches(mesh, element_triangle, element_rings, np.array(whole), outers, inner,
                                 segments, tol)
    patch_node, element_patches = patches
    return Cover(mesh, element_triangle, element_patches, tuple(element_rings),
                 np.array(element_material, np.int64), patch_node, weights, tuple(crack_lines))


def _physical_patches(mesh, element_triangle, element_rings, whole, outers, inner, segments, tol):
    """Union the vertex slots (element, k) of pieces that touch across an edge at node
    tri[k]; each class is one physical patch."""
    tri = mesh.triangles
    n_el = len(element_triangle)
    uf = _UnionFind(3 * n_el)
    by_triangle = {}
    for e, t in enumerate(element_triangle):
        by_triangle.setdefault(int(t), []).append(e)
    # Each interior mesh edge and the two triangles that share it.
    local = np.array([[0, 1], [1, 2], [2, 0]])
    pairs = tri[:, local]  # (m, 3, 2)
    key = np.sort(pairs, axis=2).reshape(-1, 2)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key_s = key[order]
    same = np.all(key_s[1:] == key_s[:-1], axis=1)
    scale = np.max(np.ptp(mesh.nodes, axis=0))
    for i in np.nonzero(same)[0]:
        f1, f2 = order[i], order[i + 1]
        t1, t2 = f1 // 3, f2 // 3
        el1, el2 = by_triangle.get(int(t1), []), by_triangle.get(int(t2), [])
        if not el1 or not el2:
            continue
        a, b = key_s[i]
        if whole[el1[0]] and whole[el2[0]]:
            links = [(el1[0], el2[0])]
        else:
            links = _edge_links(mesh.nodes[a], mesh.nodes[b], el1, el2, element_rings, outers,
                                inner, segments, tol * scale)
        for e1, e2 in links:
            for node in (a, b):
                k1 = int(np.nonzero(tri[t1] == node)[0][0])
                k2 = int(np.nonzero(tri[t2] == node)[0][0])
                uf.union(3 * e1 + k1, 3 * e2 + k2)
    roots = np.array([uf.find(i) for i in range(3 * n_el)])
    _, label = np.unique(roots, return_inverse=True)
    element_patches = label.reshape(n_el, 3)
    patch_node = np.empty(label.max() + 1, np.int64)
    patch_node[label] = tri[element_triangle].reshape(-1)
    return patch_node, element_patches


def _edge_links(pa, pb, el1, el2, element_rings, outers, inner, segments, eps):
    """Pairs of pieces (one each side) that share a stretch of the edge pa-pb inside the
    body and off every crack."""
    cuts = [0.0, 1.0]
    for ring in outers + inner:
        cuts += list(geometry.segment_polygon_crossings(pa, pb, ring))
    for p, q in segments:
        cuts += list(geometry.segment_polygon_crossings(pa, pb, np.array([p, q])))
    cuts = np.unique(np.array(cuts))
    d = pb - pa
    normal = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    links = set()
    for t0, t1 in zip(cuts[:-1], cuts[1:]):
        if (t1 - t0) * np.linalg.norm(d) <= eps:
            continue
        mid = pa + 0.5 * (t0 + t1) * d
        if any(_on_segment(mid, p, q, eps) for p, q in segments):
            continue
        step = 10 * eps
        side1 = [e for e in el1 if _winding(element_rings[e], mid + step * normal) > 0.5
                 or _winding(element_rings[e], mid - step * normal) > 0.5]
        side2 = [e for e in el2 if _winding(element_rings[e], mid + step * normal) > 0.5
                 or _winding(element_rings[e], mid - step * normal) > 0.5]
        for e1 in side1:
            for e2 in side2:
                links.add((e1, e2))
    return sorted(links)


def _on_segment(x, p, q, eps):
    d = q - p
    t = np.clip(np.dot(x - p, d) / np.dot(d, d), 0, 1)
    return np.linalg.norm(p + t * d - x) <= eps
