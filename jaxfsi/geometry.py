"""Host-side (numpy) geometry for building scenes: lattices, polylines, distances.

Convention: a wall polyline is an (m, 2) array of vertices [m]; the fluid lies on its
left (the left normal of each segment points into the fluid).
"""

import math

import numpy as np


def lattice(lower, upper, dx, origin=(0.0, 0.0)):
    """Points of the lattice ``origin + (i + 1/2, j + 1/2) dx`` inside the box [lower, upper]."""
    lower, upper, origin = (np.asarray(a, np.float64) for a in (lower, upper, origin))
    first = np.ceil((lower - origin) / dx - 0.5 - 1e-9)
    last = np.floor((upper - origin) / dx - 0.5 + 1e-9)
    ii = np.arange(first[0], last[0] + 1)
    jj = np.arange(first[1], last[1] + 1)
    gx, gy = np.meshgrid(origin[0] + (ii + 0.5) * dx, origin[1] + (jj + 0.5) * dx, indexing="xy")
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def aligned_edges(polygon) -> list[tuple[int, float]]:
    """The axis-aligned edges of ``polygon``: ``[(axis, coordinate [m])]``, axis 0 for an
    edge at constant x, 1 at constant y."""
    poly = np.asarray(polygon, np.float64)
    return [(axis, float(a[axis])) for a, b in zip(poly, np.roll(poly, -1, axis=0)) for axis in (0, 1)
            if abs(a[axis] - b[axis]) <= 1e-12 * max(1.0, abs(a[axis]))]


def fitting_spacing(lengths, dx) -> float | None:
    """The largest spacing <= ``dx`` that divides every one of ``lengths`` [m] (a common
    divisor to 1e-9 relative), or None where they have none above dx / 1000."""
    lengths = [abs(v) for v in lengths if abs(v) > 1e-12]
    g = lengths[0]
    for v in lengths[1:]:
        a, b = max(g, v), min(g, v)
        while b > 1e-9 * max(lengths):
            a, b = b, a % b
            if b > a - 1e-9 * max(lengths):
                b = 0.0
        g = a
    n = math.ceil(g / dx - 1e-9)
    return g / n if g / n > dx / 1000 else None


def inside_polygon(points, polygon):
    """Even-odd rule: which ``points`` (n, 2) lie inside the closed ``polygon`` (m, 2)."""
    points = np.asarray(points, np.float64)
    poly = np.asarray(polygon, np.float64)
    x, y = points[:, 0:1], points[:, 1:2]
    a, b = poly, np.roll(poly, -1, axis=0)
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return np.sum(crosses & (x < x_cross), axis=1) % 2 == 1


def polyline_lengths(polyline):
    seg = np.diff(np.asarray(polyline, np.float64), axis=0)
    return np.hypot(seg[:, 0], seg[:, 1])


def sample_by_arc_length(polyline, spacing):
    """Points along ``polyline`` every ``spacing`` of arc length (paper Fig. 6).

    The spacing is adjusted to divide the total length evenly and the first point sits
    half a spacing from the start, so two points are never closer than the spacing,
    corners included. Returns positions (k, 2), left normals (k, 2), and the spacing.
    """
    poly = np.asarray(polyline, np.float64)
    lengths = polyline_lengths(poly)
    if np.any(lengths <= 0):
        raise ValueError("a wall polyline has a zero-length segment")
    total = lengths.sum()
    k = max(int(round(total / spacing)), 1)
    ds = total / k
    s = (np.arange(k) + 0.5) * ds
    ends = np.cumsum(lengths)
    seg = np.minimum(np.searchsorted(ends, s, side="right"), len(lengths) - 1)
    t = (s - (ends[seg] - lengths[seg])) / lengths[seg]
    d = (poly[seg + 1] - poly[seg]) / lengths[seg, None]
    points = poly[seg] + t[:, None] * (poly[seg + 1] - poly[seg])
    normals = np.stack([-d[:, 1], d[:, 0]], axis=1)
    return points, normals, ds


def distance_to_polyline(points, polyline):
    """Distance (n,) from ``points`` to ``polyline`` and the signed side (+1: fluid side).

    The side uses the pseudo-normal at the nearest point (a vertex takes the mean of its
    segments' normals), which is exact for points around convex and concave corners.
    """
    p = np.asarray(points, np.float64)
    poly = np.asarray(polyline, np.float64)
    a, b = poly[:-1], poly[1:]
    ab = b - a
    ll = np.sum(ab * ab, axis=1)
    t = np.clip(np.einsum("nsk,sk->ns", p[:, None] - a[None], ab) / ll, 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    dist = np.linalg.norm(p[:, None] - nearest, axis=2)
    s = np.argmin(dist, axis=1)
    rows = np.arange(len(p))
    seg_normal = np.stack([-ab[:, 1], ab[:, 0]], axis=1) / np.sqrt(ll)[:, None]
    normal = seg_normal[s].copy()
    at_start = (t[rows, s] <= 0.0) & (s > 0)
    at_end = (t[rows, s] >= 1.0) & (s < len(ab) - 1)
    normal[at_start] += seg_normal[s[at_start] - 1]
    normal[at_end] += seg_normal[s[at_end] + 1]
    side = np.sign(np.sum((p - nearest[rows, s]) * normal, axis=1))
    return dist[rows, s], side
