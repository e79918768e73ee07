"""Host-side polygon geometry of the NMM covers: clipping and simplex integration.

Polygons are (m, 2) float64 vertex arrays, counter-clockwise for material and clockwise
for holes, so that signed integrals add up over a body with holes. Simplex integration
(Shi 1991; paper refs. 17, 36): the integral of a polynomial over a polygon is the sum of
its integrals over the signed triangles (v0, v_k, v_k+1) of a fan from one vertex, each
integrated exactly; concave pieces and holes come out right through the signs.
"""

import numpy as np

# Symmetric triangle rules in barycentric coordinates: degree 2 (Strang & Fix, 3 points,
# interior) and degree 4 (Dunavant 1985, 6 points). Weights sum to 1 (times the area).
_A2 = 1.0 / 6.0
RULES = {
    2: (np.array([[_A2, _A2, 1 - 2 * _A2], [_A2, 1 - 2 * _A2, _A2], [1 - 2 * _A2, _A2, _A2]]),
        np.full(3, 1.0 / 3.0)),
    4: (np.array([
        [0.445948490915965, 0.445948490915965, 0.108103018168070],
        [0.445948490915965, 0.108103018168070, 0.445948490915965],
        [0.108103018168070, 0.445948490915965, 0.445948490915965],
        [0.091576213509771, 0.091576213509771, 0.816847572980459],
        [0.091576213509771, 0.816847572980459, 0.091576213509771],
        [0.816847572980459, 0.091576213509771, 0.091576213509771]]),
        np.array([0.223381589678011] * 3 + [0.109951743655322] * 3)),
}


def cross(a, b):
    """z-component of the cross product of 2D vectors (..., 2)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def signed_area(poly):
    """Signed area [m^2] (positive counter-clockwise)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def moments(poly):
    """Exact integrals of 1, x, y, x^2, xy, y^2 over a polygon (Green's theorem), signed
    like :func:`signed_area`. Returns an array (6,)."""
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    c = x0 * y1 - x1 * y0
    return np.array([
        np.sum(c) / 2,
        np.sum(c * (x0 + x1)) / 6,
        np.sum(c * (y0 + y1)) / 6,
        np.sum(c * (x0 * x0 + x0 * x1 + x1 * x1)) / 12,
        np.sum(c * (x0 * y1 + 2 * x0 * y0 + 2 * x1 * y1 + x1 * y0)) / 24,
        np.sum(c * (y0 * y0 + y0 * y1 + y1 * y1)) / 12,
    ])


def clip_halfplane(poly, point, normal):
    """The part of ``poly`` where (x - point) . normal >= 0 (Sutherland-Hodgman).

    Works for concave polygons too: where the result has several pieces they come joined
    by zero-area bridges along the line, which integrate to nothing.
    """
    if len(poly) == 0:
        return poly
    s = (poly - point) @ normal
    out = []
    for k in range(len(poly)):
        a, b, sa, sb = poly[k], poly[(k + 1) % len(poly)], s[k], s[(k + 1) % len(poly)]
        if sa >= 0:
            out.append(a)
        if (sa >= 0) != (sb >= 0):
            out.append(a + (sa / (sa - sb)) * (b - a))
    return np.array(out).reshape(-1, 2)


def material_edges(rings, tol=1e-12):
    """The edges (k, 2, 2) [m] of ``rings`` that bound material: each ring edge less the
    parts that collinear edges run back over, so the zero-area bridges and spikes
    :func:`clip_halfplane` leaves are not taken for boundary. ``tol`` is relative to the
    rings' size."""
    edges = np.concatenate([np.stack([r, np.roll(r, -1, axis=0)], axis=1) for r in rings if len(r)])
    length = np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1)
    edges, length = edges[length > 0], length[length > 0]
    eps = tol * max(float(np.max(np.ptp(edges.reshape(-1, 2), axis=0))), 1e-300)
    kept = []
    for (a, b), size in zip(edges, length):
        u = (b - a) / size
        along = edges - a
        lined = (np.abs(cross(u, along[:, 0])) <= eps) & (np.abs(cross(u, along[:, 1])) <= eps)
        t = along[lined] @ u  # (j, 2): where each collinear edge starts and ends along this one
        cuts = np.unique(np.clip(np.concatenate([[0.0, size], t.ravel()]), 0.0, size))
        middle = 0.5 * (cuts[:-1] + cuts[1:])
        lo, hi = np.minimum(t[:, 0], t[:, 1]), np.maximum(t[:, 0], t[:, 1])
        net = np.sum(np.sign(t[:, 1] - t[:, 0])[None] * ((middle[:, None] > lo) & (middle[:, None] < hi)),
                     axis=1)
        at = {0.0: a, size: b}  # the edge's own ends exactly, so shared edges still match
        kept += [(at.get(s, a + s * u), at.get(e, a + e * u))
                 for s, e, n in zip(cuts[:-1], cuts[1:], net) if n > 0 and e - s > eps]
    return np.array(kept, np.float64).reshape(-1, 2, 2)


def clip_convex(poly, convex):
    """``poly`` clipped to the convex counter-clockwise polygon ``convex``."""
    for k in range(len(convex)):
        a, b = convex[k], convex[(k + 1) % len(convex)]
        poly = clip_halfplane(poly, a, np.array([a[1] - b[1], b[0] - a[0]]))
        if len(poly) < 3:
            return np.zeros((0, 2))
    return poly


def fan_quadrature(poly, degree):
    """Quadrature points (k, 2) and signed weights (k,) [m^2] over ``poly``, exact for
    polynomials up to ``degree`` (2 or 4): the rule on every fan triangle."""
    bary, w = RULES[degree]
    a = poly[0]
    b, c = poly[1:-1], poly[2:]
    area = 0.5 * ((b[:, 0] - a[0]) * (c[:, 1] - a[1]) - (c[:, 0] - a[0]) * (b[:, 1] - a[1]))
    pts = (bary[None, :, 0:1] * a + bary[None, :, 1:2] * b[:, None] + bary[None, :, 2:3] * c[:, None])
    weights = area[:, None] * w[None, :]
    keep = np.abs(area) > 0
    return pts[keep].reshape(-1, 2), weights[keep].reshape(-1)


def segments_cross(p, q, a, b):
    """Whether the open segments pq and ab cross at one interior point of both."""
    d1 = cross(q - p, a - p)
    d2 = cross(q - p, b - p)
    d3 = cross(b - a, p - a)
    d4 = cross(b - a, q - a)
    return (d1 * d2 < 0) & (d3 * d4 < 0)


def is_simple(poly):
    """True when no two non-adjacent edges of the closed polygon meet and no edge is
    degenerate."""
    m = len(poly)
    a, b = poly, np.roll(poly, -1, axis=0)
    if np.any(np.all(np.isclose(a, b, rtol=0, atol=1e-14), axis=1)):
        return False
    for i in range(m):
        others = [j for j in range(m) if j not in (i, (i + 1) % m, (i - 1) % m)]
        if others and np.any(segments_cross(a[i], b[i], a[others], b[others])):
            return False
    return True


def segment_polygon_crossings(p, q, poly):
    """Parameters t in (0, 1) where the segment p + t (q - p) crosses the edges of the
    closed ``poly``, sorted."""
    a, b = poly, np.roll(poly, -1, axis=0)
    r, s = q - p, b - a
    denom = cross(r, s)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross(a - p, s) / denom
        u = cross(a - p, r) / denom
    hit = (np.abs(denom) > 1e-300) & (t > 0) & (t < 1) & (u >= 0) & (u < 1)
    return np.sort(t[hit])
