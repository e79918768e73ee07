"""A crack in the NMM solid: where and which way it grows, its path, and a growth event
inside the compiled step.

The criterion: Mohr-Coulomb with a tension cut-off (Wu & Wong 2012, the paper's ref. 49,
used for the Koyna dam, section 5.3). Stresses are tension-positive, (..., 2, 2) [Pa].
With principal stresses s1 >= s2 (s1 along the unit vector n1), centre c = (s1 + s2) / 2
and radius R = (s1 - s2) / 2 of Mohr's circle:

- tension: s1 >= t0; the crack opens normal to the major principal stress of the tip's
  singular field (:func:`kink_angle`: straight on in mode I whatever the stress along the
  crack);
- shear: R >= C cos(phi) - c sin(phi), the circle touching the Mohr-Coulomb line
  tau = C - sigma_n tan(phi); the crack runs along one of the two conjugate planes at
  +-(45 deg + phi / 2) from n1 (the one nearer a preferred direction).

Tension is checked first (the cut-off bounds the envelope on the tension side). Every
function is branch-free and keeps finite gradients at a hydrostatic state (R = 0), where
the principal directions are undefined.

The path: :class:`Cracks` holds, with a fixed capacity (no recompilation as a crack
grows), every segment [m] with the crack it belongs to and the mode that made it
(:data:`INITIAL` for the scene's given segments, else TENSION or SHEAR), and one tip per
crack with its heading (the unit direction of its last segment). :func:`extend` appends
a segment at a tip; a growth event with no free slot sets ``overflow`` instead, which the
host reports with :func:`check`, naming the capacity and the value to pass.

Growth (:func:`grow`): at each tip, the stress ahead of it (:func:`tip_stress`) against
the criterion; where it fails, the tip crosses that element to its far edge
(:func:`exit_point`), the element is cut and the patches it separates split
(:func:`.topology.apply_cut`), and the crack gets the segment. Tips are visited in order
(deterministic); one event a tip a call.
"""

import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..errors import CapacityError
from . import elastic, topology
from .geometry import cross

#: failure modes (recorded per crack segment)
INTACT, TENSION, SHEAR = 0, 1, 2


class Strength(NamedTuple):
    """Tensile strength t0 [Pa], cohesion C [Pa], friction angle phi [rad]."""

    t0: object
    cohesion: object
    phi: object


def strength(material, index=0) -> Strength:
    """The :class:`Strength` of material ``index`` of a :class:`~jaxfsi.nmm.elastic.Material`
    (its t0, cohesion and phi leaves, validated when it was made); refused without one."""
    if material.t0 is None:
        raise ValueError("the material has no strength: give it t0, cohesion and phi to let it crack")
    return Strength(material.t0[index], material.cohesion[index], material.phi[index])


def principal(stress):
    """``(s1, s2, n1)``: principal stresses s1 >= s2 [Pa] and the unit vector (..., 2) of
    s1; at R = 0 (any direction is principal) n1 = (1, 0), with zero gradient."""
    sxx, syy, sxy = stress[..., 0, 0], stress[..., 1, 1], stress[..., 0, 1]
    c, d = 0.5 * (sxx + syy), 0.5 * (sxx - syy)
    r2 = d * d + sxy * sxy
    round_off = r2 > 1e-30 * (c * c + r2)
    r = jnp.sqrt(jnp.where(round_off, r2, 1.0)) * round_off
    # n1 = (cos t, sin t) with tan 2t = sxy / d: the half-angle of the unit vector (d, sxy) / R
    safe_r = jnp.where(round_off, r, 1.0)
    cos2, sin2 = jnp.where(round_off, d / safe_r, 1.0), jnp.where(round_off, sxy / safe_r, 0.0)
    # half angles, t in (-90, 90] deg: sin t takes the sign of sin 2t; each root guarded
    # where its argument is 0 (its derivative is infinite there)
    cos1 = jnp.sqrt(jnp.where(cos2 > -1.0, 0.5 * (1.0 + cos2), 1.0)) * (cos2 > -1.0)
    sin1 = (jnp.where(sin2 < 0, -1.0, 1.0) * (cos2 < 1.0)
            * jnp.sqrt(jnp.where(cos2 < 1.0, 0.5 * (1.0 - cos2), 1.0)))
    return c + r, c - r, jnp.stack([cos1, sin1], axis=-1)


class Failure(NamedTuple):
    """``mode`` (INTACT, TENSION or SHEAR), the crack's unit ``direction`` (..., 2) and the
    ``utilisation`` [-]: the larger of s1 / t0 and R / (C cos phi - c sin phi) (>= 1: fails;
    inf where the Mohr-Coulomb line lies below the circle's centre)."""

    mode: object
    direction: object
    utilisation: object


def _rotate(v, angle):
    ca, sa = jnp.cos(angle), jnp.sin(angle)
    return jnp.stack([ca * v[..., 0] - sa * v[..., 1], sa * v[..., 0] + ca * v[..., 1]], axis=-1)


def _toward(v, prefer):
    """v or -v, whichever points along ``prefer`` (v where they are orthogonal)."""
    sign = jnp.where(jnp.sum(v * prefer, axis=-1) < 0, -1.0, 1.0)
    return v * sign[..., None]


def kink_angle(stress, heading):
    """The angle [rad] (counter-clockwise from the unit ``heading`` (..., 2)) that takes a
    crack running along ``heading`` normal to the major principal stress of its tip's
    singular field: the stress ahead with its component along the crack (the T-stress, not
    singular, which makes the stress ahead of a mode-I tip nearly equibiaxial and its
    principal axes undefined) taken out, from the normal and shear tractions on the crack's
    line, s_nn ~ K_I and s_tn ~ K_II: theta = -atan2(2 s_tn, s_nn) / 2. Straight on in mode
    I; back onto the line normal to a uniaxial load from a crack inclined to it (where the
    largest-hoop-stress rule's -2 K_II / K_I overshoots it twice over, and elements-long
    segments zig-zag); straight on where s_nn <= 0."""
    normal = jnp.stack([-heading[..., 1], heading[..., 0]], axis=-1)
    traction = jnp.einsum("...ij,...j->...i", stress, normal)
    k1, k2 = jnp.sum(traction * normal, axis=-1), jnp.sum(traction * heading, axis=-1)
    opens = k1 > 0  # else no mode-I field ahead to turn the crack by: straight on
    return jnp.where(opens, -0.5 * jnp.arctan2(2.0 * k2, jnp.where(opens, k1, 1.0)), 0.0)


def crack_direction(stress, strength: Strength, mode, prefer):
    """The unit direction (..., 2) a crack of ``mode`` runs in under ``stress``: in tension,
    ``prefer`` (the tip's heading) turned by :func:`kink_angle` (normal to the major
    principal stress of the tip's singular field); else along the conjugate Mohr-Coulomb
    plane nearer ``prefer``, its sense along ``prefer``."""
    _, _, n1 = principal(stress)
    angle = 0.25 * math.pi + 0.5 * strength.phi
    plus, minus = _rotate(n1, angle), _rotate(n1, -angle)
    nearer_plus = jnp.abs(jnp.sum(plus * prefer, axis=-1)) >= jnp.abs(jnp.sum(minus * prefer, axis=-1))
    plane = _toward(jnp.where(nearer_plus[..., None], plus, minus), prefer)
    opening = _rotate(prefer, kink_angle(stress, prefer))
    return jnp.where((mode == TENSION)[..., None], opening, plane)


def criterion(stress, strength: Strength, prefer):
    """The :class:`Failure` of a stress state (..., 2, 2) [Pa]: ``prefer`` (..., 2) picks the
    sense of the direction, and of the two conjugate shear planes the one nearer it (the
    tip's current direction, so a crack runs on rather than turning back)."""
    s1, s2, _ = principal(stress)
    c, r = 0.5 * (s1 + s2), 0.5 * (s1 - s2)
    t0, cohesion, phi = strength
    tension = s1 / t0
    capacity = cohesion * jnp.cos(phi) - c * jnp.sin(phi)
    shear = jnp.where(capacity > 0, r / jnp.where(capacity > 0, capacity, 1.0), jnp.inf)
    mode = jnp.where(tension >= 1, TENSION, jnp.where(shear >= 1, SHEAR, INTACT))
    return Failure(mode, crack_direction(stress, strength, mode, prefer), jnp.maximum(tension, shear))


class Exit(NamedTuple):
    """Where a crack segment from a tip leaves the triangle it enters: the ``point`` (2,)
    [m] on the triangle's boundary, the ``triangle`` index, and ``found`` (False where the
    ray leaves the mesh: no triangle lies ahead of the tip)."""

    point: object
    triangle: object
    found: object


def exit_point(nodes, triangles, x, direction, tol):
    """The one-element growth step (the paper keeps tips on manifold-element boundaries,
    section 5.3): from the tip ``x`` (2,) [m] along the unit ``direction`` (2,), the
    triangle of the mathematical cover (``nodes`` (n, 2), counter-clockwise ``triangles``
    (m, 3)) just ahead of the tip (the one holding x + tol direction) and the point where
    the ray leaves it. Branch-free over all triangles (no host loop); ``tol`` [m], a small
    fraction of the element size, steps off the edge the tip sits on."""
    xy = nodes[triangles]  # (m, 3, 2)
    edge = jnp.roll(xy, -1, axis=1) - xy  # (m, 3, 2): edge k from vertex k to k + 1
    ahead = x + tol * direction
    # inside (counter-clockwise): ahead is left of (or on) every edge, to round-off
    scale = jnp.sum(edge * edge, axis=-1)
    side = cross(edge, ahead - xy)
    inside = jnp.all(side >= -1e-12 * scale, axis=1)
    triangle = jnp.argmax(inside)
    found = inside[triangle]
    a, e = xy[triangle], edge[triangle]  # (3, 2)
    denom = cross(direction, e)  # x + s d = a + t e
    parallel = jnp.abs(denom) <= 1e-14 * jnp.sqrt(scale[triangle])
    safe = jnp.where(parallel, 1.0, denom)
    s = cross(a - x, e) / safe
    t = cross(a - x, direction) / safe
    hits = ~parallel & (t >= -1e-12) & (t <= 1 + 1e-12) & (s > tol)
    s = jnp.min(jnp.where(hits, s, jnp.inf))
    point = x + jnp.where(jnp.isfinite(s), s, 0.0) * direction
    return Exit(point, triangle, found & jnp.isfinite(s))


#: the mode of a segment the scene gave (not grown)
INITIAL = 0


class Cracks(eqx.Module):
    """``segments`` (S, 2, 2) [m] (end points), ``owner`` (S,) the crack of each (-1: a
    free slot), ``mode`` (S,), ``count`` () used slots; ``tip`` (T, 2) [m] and ``heading``
    (T, 2) of each crack's growing end, ``active`` (T,) whether it may still grow;
    ``overflow`` () a growth event that found no free slot."""

    segments: jax.Array
    owner: jax.Array
    mode: jax.Array
    count: jax.Array
    tip: jax.Array
    heading: jax.Array
    active: jax.Array
    overflow: jax.Array

    @property
    def capacity(self) -> int:
        return self.segments.shape[0]


def from_polylines(polylines, capacity: int, dtype=None) -> Cracks:
    """The scene's cracks (polylines (k >= 2, 2) [m]), each growing from its last vertex,
    with room for ``capacity`` segments in all. Refused when a polyline is malformed, has
    a zero-length segment, or the capacity cannot hold the given segments."""
    dtype = dtype or jnp.result_type(float)
    lines = [np.asarray(p, np.float64) for p in polylines]
    for k, line in enumerate(lines):
        if line.ndim != 2 or line.shape[0] < 2 or line.shape[1] != 2 or not np.all(np.isfinite(line)):
            raise ValueError(f"crack {k} must be a finite polyline of shape (k >= 2, 2), got {line.shape}")
        if np.any(np.linalg.norm(np.diff(line, axis=0), axis=1) == 0):
            raise ValueError(f"crack {k} has a zero-length segment")
    given = sum(len(line) - 1 for line in lines)
    if not (isinstance(capacity, int) and capacity >= given):
        raise ValueError(f"the crack capacity ({capacity}) must be an integer of at least the {given} "
                         f"segments given")
    segments = np.zeros((capacity, 2, 2))
    owner = -np.ones(capacity, np.int32)
    row = 0
    for k, line in enumerate(lines):
        n = len(line) - 1
        segments[row:row + n] = np.stack([line[:-1], line[1:]], axis=1)
        owner[row:row + n] = k
        row += n
    tip = np.array([line[-1] for line in lines]).reshape(-1, 2)
    last = np.array([line[-1] - line[-2] for line in lines]).reshape(-1, 2)
    heading = last / np.linalg.norm(last, axis=1, keepdims=True) if len(lines) else last
    return Cracks(jnp.asarray(segments, dtype), jnp.asarray(owner), jnp.full(capacity, INITIAL, jnp.int32),
                  jnp.int32(given), jnp.asarray(tip, dtype), jnp.asarray(heading, dtype),
                  jnp.ones(len(lines), bool), jnp.zeros((), bool))


def extend(cracks: Cracks, crack, point, mode, grows=True) -> Cracks:
    """Crack ``crack``'s tip moved to ``point`` (2,) [m] by a new segment made in ``mode``,
    where ``grows`` (and the crack is active); no free slot: unchanged but ``overflow``.
    Traceable (``crack``, ``mode`` and ``grows`` may be traced)."""
    grows = jnp.asarray(grows) & cracks.active[crack]
    room = cracks.count < cracks.capacity
    write = grows & room
    slot = jnp.where(write, cracks.count, cracks.capacity)  # out of range: dropped
    start = cracks.tip[crack]
    step = point - start
    length = jnp.sqrt(jnp.sum(step * step))
    heading = jnp.where(length > 0, step / jnp.where(length > 0, length, 1.0), cracks.heading[crack])
    return Cracks(
        cracks.segments.at[slot].set(jnp.stack([start, point]), mode="drop"),
        cracks.owner.at[slot].set(jnp.asarray(crack, cracks.owner.dtype), mode="drop"),
        cracks.mode.at[slot].set(jnp.asarray(mode, cracks.mode.dtype), mode="drop"),
        cracks.count + write.astype(cracks.count.dtype),
        cracks.tip.at[crack].set(jnp.where(write, point, start)),
        cracks.heading.at[crack].set(jnp.where(write, heading, cracks.heading[crack])),
        cracks.active,
        cracks.overflow | (grows & ~room))


def lengths(cracks: Cracks):
    """Crack length [m] in all and the share of the grown length made in tension."""
    d = cracks.segments[:, 1] - cracks.segments[:, 0]
    each = jnp.sqrt(jnp.sum(d * d, axis=-1)) * (cracks.owner >= 0)
    grown = jnp.sum(jnp.where((cracks.mode == TENSION) | (cracks.mode == SHEAR), each, 0.0))
    tension = jnp.sum(jnp.where(cracks.mode == TENSION, each, 0.0))
    return jnp.sum(each), jnp.where(grown > 0, tension / jnp.where(grown > 0, grown, 1.0), 0.0)


def check(cracks: Cracks) -> None:
    """Raise on the host if a growth event found no free segment slot."""
    if bool(cracks.overflow):
        raise CapacityError(f"crack_capacity={cracks.capacity} is too small: a crack grew past it; rerun "
                            f"with crack_capacity >= {2 * cracks.capacity}")


def _element_ahead(topo: topology.Topology, triangle):
    """The whole element slot of ``triangle`` (found: a whole one exists)."""
    match = (topo.element_triangle == triangle) & (topo.element_piece == topology.WHOLE)
    return jnp.argmax(match), jnp.any(match)


def _mean_ahead(x, weight, stress, tip, heading, radius):
    d = x - tip
    near = (jnp.sum(d * d, axis=1) <= radius * radius) & (d @ heading >= 0)
    w = jnp.where(near, weight, 0.0)
    return jnp.sum(w[:, None, None] * stress, axis=0) / jnp.maximum(jnp.sum(w), jnp.finfo(w.dtype).tiny)


def tip_stress(model, material, topo: topology.Topology, u, tip, heading, radius):
    """The mean Cauchy stress (2, 2) [Pa] ahead of a tip: over the quadrature points within
    ``radius`` [m] of it on the side its ``heading`` points to, weighted by their weights."""
    stress = elastic.stress(model, material, topo.points, u)
    x = topology.positions(topo, topo.points)
    return _mean_ahead(x, topo.points.weight, stress, tip, heading, radius)


def grow(model, material, topo: topology.Topology, cracks: Cracks, u, tol, radius, direction_radius):
    """One growth event at most per tip, the strength that of the element ahead's material
    (:func:`.strength`): whether and in which mode from :func:`tip_stress`
    within ``radius`` [m] (the stress at the tip, a small radius), the direction from it
    within ``direction_radius`` (a wider, non-local mean, as Wells & Sluys 2001 take the
    direction: one element's stress swings with the mesh's asymmetry and turns a mode-I
    crack off its line, while a wide mean for the check reaches into a bending
    specimen's compressed side and arrests it). ``u`` (P, k): patch DOFs, copied to the
    patches a cut splits off; ``tol`` [m] a small fraction of the element size. Returns
    ``(topology, cracks, u, source, grew (T,))``: ``source`` (P,) maps any other per-patch
    array the same way (``free = free[source]``)."""
    def visit(carry, i):
        topo, cracks, u, composed = carry
        x, heading = cracks.tip[i], cracks.heading[i]
        ahead = exit_point(topo.nodes, topo.triangles, x, heading, tol)
        slot, whole = _element_ahead(topo, ahead.triangle)
        limits = strength(material, topo.element_material[slot])
        points = topology.positions(topo, topo.points)
        stress = elastic.stress(model, material, topo.points, u)
        near = _mean_ahead(points, topo.points.weight, stress, x, heading, radius)
        wide = _mean_ahead(points, topo.points.weight, stress, x, heading, direction_radius)
        failure = criterion(near, limits, heading)
        direction = crack_direction(wide, limits, failure.mode, heading)
        path = exit_point(topo.nodes, topo.triangles, x, direction, tol)
        target, whole_target = _element_ahead(topo, path.triangle)
        grows = (cracks.active[i] & (failure.mode != INTACT) & ahead.found & whole & path.found
                 & whole_target)
        topo, source = topology.apply_cut(topo, target, x, path.point, grows)
        u = u[source]
        cracks = extend(cracks, i, path.point, failure.mode, grows)
        return (topo, cracks, u, composed[source]), grows

    start = (topo, cracks, u, jnp.arange(u.shape[0], dtype=jnp.int32))
    (topo, cracks, u, source), grew = jax.lax.scan(visit, start, jnp.arange(cracks.tip.shape[0]))
    return topo, cracks, u, source, grew
