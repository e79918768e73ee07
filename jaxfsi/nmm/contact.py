"""Contact of crack faces: a penalty on their interpenetration with Coulomb friction
(issue 6, build 4).

Each cut manifold element (a slot with a partner, :class:`~.topology.Topology`) has its
cut line's chord through its triangle; :func:`faces` puts ``points`` Gauss points on it,
each evaluated on both pieces (the two sides of the crack there). The gap
g = u_1 - u_0 (piece 1, right of the line, less piece 0) has a normal part g_n = g . n
(n from piece 0 to piece 1: positive open) and a tangential one g_t = g . t. Open faces
carry nothing (no cohesion once cracked). Closed ones, g_n < 0, carry the pressure
p = k_n (-g_n) and a friction traction from a return mapping on the tangential slip: the
trial tau = k_t (g_t - s) sticks where |tau| <= mu p' (mu = tan phi of the element's
material) and slides at |tau| = mu p' otherwise, the anchor slip s and the pressure p'
carried from the end of the previous step (:class:`History`, :func:`history`). The
friction's limit lags a step: within a step it does not depend on the pressure, so the
Newton tangent (:func:`tangent`: k_n n n^T on the closed points, k_t t t^T on the sticking
ones, the secant on the sliding ones) is symmetric (for CG); with the pressure's coupling left out of a
tangent instead, Newton diverges (a slipping face's friction follows the huge normal
stiffness, which nothing tangential resists). A block sliding on a face has a steady
pressure, so its friction is exact. k_n = k_t = ``penalty`` E / h (h the triangle's size):
a closed face penetrates by p h / (penalty E). Faces are paired point to point in the
reference configuration (small slip, or slip along a straight face).
"""

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import elastic, geometry, topology


@dataclasses.dataclass(frozen=True)
class ContactRule:
    """Penalty ``penalty`` (k_n = penalty E / h [Pa/m]), ``points`` Gauss points on each
    cut chord, and the Newton ``iterations`` a step with contact takes (at least)."""

    penalty: float = 100.0
    points: int = 2
    iterations: int = 4

    def __post_init__(self):
        if not (math.isfinite(self.penalty) and self.penalty > 0):
            raise ValueError(f"the contact penalty must be positive, got {self.penalty!r}")
        if self.points not in (1, 2, 3):
            raise ValueError(f"contact points per chord must be 1, 2 or 3, got {self.points!r}")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise ValueError(f"contact Newton iterations must be a positive integer, got {self.iterations!r}")


class History(NamedTuple):
    """Per contact point (element slots x points,): the anchor ``slip`` [m] and the
    ``pressure`` [Pa] at the end of the last step."""

    slip: jax.Array
    pressure: jax.Array


def no_history(n_slots: int, rule: ContactRule, dtype) -> History:
    """The :class:`History` of faces never in contact."""
    zero = jnp.zeros(n_slots * rule.points, dtype)
    return History(zero, zero)


class Faces(NamedTuple):
    """Contact points (N = slots x points): ``sides`` the two pieces' :class:`Points`
    (0 then 1, each N), unit ``normal`` and ``tangent`` (N, 2), chord ``weight`` (N,) [m]
    (0 where the slot is not cut), ``stiffness`` k_n (N,) [Pa/m], friction ``mu`` (N,) and
    the :class:`History`."""

    sides: tuple
    normal: jax.Array
    tangent: jax.Array
    weight: jax.Array
    stiffness: jax.Array
    mu: jax.Array
    history: History


def _chord(weights, p, q):
    """The parameters s0 <= s1 of the line p + s (q - p) inside the triangle whose
    barycentric functions are ``weights`` (3, 3) (s0 = s1 where it misses it)."""
    a = weights[:, 0] + weights[:, 1:] @ p
    b = weights[:, 1:] @ (q - p)
    safe = jnp.where(b == 0, 1.0, b)
    lo = jnp.max(jnp.where(b > 0, -a / safe, -jnp.inf))
    hi = jnp.min(jnp.where(b < 0, -a / safe, jnp.inf))
    return lo, jnp.maximum(lo, hi)


def faces(material, topo: topology.Topology, rule: ContactRule, history: History) -> Faces:
    """The contact points of every cut element of ``topo`` (traced; fixed size) with their
    ``history``."""
    s_gauss, w_gauss = np.polynomial.legendre.leggauss(rule.points)
    s_gauss, w_gauss = jnp.asarray(0.5 * (s_gauss + 1)), jnp.asarray(0.5 * w_gauss)
    slots = jnp.arange(topo.element_triangle.shape[0])

    def one(e):
        partner = topo.element_partner[e]
        cut = (partner >= 0) & (topo.element_triangle[e] >= 0)
        tri = jnp.maximum(topo.element_triangle[e], 0)
        weights, corners = topo.weights[tri], topo.nodes[topo.triangles[tri]]
        p, q = topo.element_line[e, 0], topo.element_line[e, 1]
        lo, hi = _chord(weights, p, q)
        lo, hi = jnp.where(cut, lo, 0.0), jnp.where(cut, hi, 0.0)  # a slot not cut has no line
        d = q - p
        length = jnp.sqrt(jnp.sum(d * d))
        t = d / jnp.where(length > 0, length, 1.0)
        x = p + (lo + (hi - lo) * s_gauss)[:, None] * d
        w = jnp.where(cut, (hi - lo) * length * w_gauss, 0.0)
        mat = topo.element_material[e]
        side0 = elastic.points_in_triangle(weights, corners, topo.element_patches[e], mat, e, x, w)
        other = jnp.maximum(partner, 0)
        side1 = elastic.points_in_triangle(weights, corners, topo.element_patches[other], mat, other, x, w)
        area = 0.5 * jnp.abs(geometry.cross(corners[1] - corners[0], corners[2] - corners[0]))
        h = jnp.sqrt(2.0 * area)
        k = jnp.full(rule.points, rule.penalty * material.E[mat] / h)
        mu = jnp.full(rule.points, jnp.tan(material.phi[mat]))
        normal = jnp.broadcast_to(jnp.stack([t[1], -t[0]]), (rule.points, 2))
        return side0, side1, normal, jnp.broadcast_to(t, (rule.points, 2)), w, k, mu

    side0, side1, normal, tangent, w, k, mu = jax.vmap(one)(slots)
    flat = lambda a: a.reshape((-1,) + a.shape[2:])  # noqa: E731
    side0, side1 = jax.tree.map(flat, side0), jax.tree.map(flat, side1)
    return Faces((side0, side1), flat(normal), flat(tangent), flat(w), flat(k), flat(mu), history)


def gaps(model, F: Faces, u):
    """(g_n, g_t) (N,) [m]: the normal (positive open) and tangential jumps u_1 - u_0."""
    g = elastic.displacement(model, F.sides[1], u) - elastic.displacement(model, F.sides[0], u)
    return jnp.sum(g * F.normal, axis=1), jnp.sum(g * F.tangent, axis=1)


class Tractions(NamedTuple):
    """Per point: pressure p >= 0 and friction traction tau [Pa], whether it is closed
    and whether it sticks."""

    pressure: jax.Array
    friction: jax.Array
    closed: jax.Array
    sticks: jax.Array


def tractions(F: Faces, g_n, g_t) -> Tractions:
    """The penalty pressure and the return-mapped Coulomb traction (its limit from the last
    step's pressure) at gaps (g_n, g_t)."""
    closed = (g_n < 0) & (F.weight > 0)
    p = jnp.where(closed, -F.stiffness * g_n, 0.0)
    trial = F.stiffness * (g_t - F.history.slip)
    limit = F.mu * F.history.pressure
    sticks = closed & (jnp.abs(trial) <= limit)
    tau = jnp.where(sticks, trial, jnp.where(closed, jnp.sign(trial) * limit, 0.0))
    return Tractions(p, tau, closed, sticks)


def _spread(model, F: Faces, n_patches, vector):
    """The generalised forces (n_patches, k) of point forces ``vector`` (N, 2) [N/m]
    applied to piece 1 and, reversed, to piece 0 (the virtual work on the gap)."""
    return (elastic.nodal_force(model, F.sides[1], vector, n_patches)
            - elastic.nodal_force(model, F.sides[0], vector, n_patches))


def force(model, F: Faces, u):
    """The contact forces' contribution to the residual, d(contact energy)/du (n_patches,
    k) [N/m]: -p n + tau t on the gap, times each point's weight."""
    T = tractions(F, *gaps(model, F, u))
    vector = F.weight[:, None] * (-T.pressure[:, None] * F.normal + T.friction[:, None] * F.tangent)
    return _spread(model, F, u.shape[0], vector)


def tangent(model, F: Faces, u):
    """w -> K_c w (n_patches, k): the contact stiffness at u, k_n n n^T on the closed
    points, k_t t t^T on the sticking ones and the secant tau / (g_t - s) t t^T on the
    sliding ones (symmetric; the secant makes each Newton iteration minimise a majorant of
    the friction's Huber-like energy, so that stick-slip does not cycle)."""
    g_n, g_t = gaps(model, F, u)
    T = tractions(F, g_n, g_t)
    kn = F.weight * F.stiffness * T.closed
    drift = jnp.abs(g_t - F.history.slip)
    secant = jnp.abs(T.friction) / jnp.where(drift > 0, drift, 1.0)
    kt = F.weight * jnp.where(T.sticks, F.stiffness, jnp.where(T.closed & (drift > 0), secant, 0.0))

    def apply(w):
        wn, wt = gaps(model, F, w)
        return _spread(model, F, w.shape[0], (kn * wn)[:, None] * F.normal + (kt * wt)[:, None] * F.tangent)

    return apply


def history(model, F: Faces, u) -> History:
    """The :class:`History` after a step ending at u: the anchor slip the tangential gap
    less the elastic part tau / k_t (all of it where the faces are open), the pressure;
    0 on slots not cut, so that a cut starts from its own gap, zero."""
    g_n, g_t = gaps(model, F, u)
    T = tractions(F, g_n, g_t)
    anchor = jnp.where(T.sticks, F.history.slip, g_t - T.friction / F.stiffness)
    cut = F.weight > 0
    return History(jnp.where(cut, anchor, 0.0), jnp.where(cut, T.pressure, 0.0))


def penetration(model, F: Faces, u):
    """The deepest interpenetration of closed faces [m] (0 where none)."""
    g_n, _ = gaps(model, F, u)
    return jnp.max(jnp.where(F.weight > 0, jnp.maximum(-g_n, 0.0), 0.0), initial=0.0)
