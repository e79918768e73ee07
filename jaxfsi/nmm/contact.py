"""Contact of crack faces: a penalty on their interpenetration with Coulomb friction,
and optionally cohesion.

Each cut manifold element (its piece 1 in a spare slot, :class:`~.topology.Topology`) has
its cut line's chord through its triangle; :func:`faces` puts ``points`` Gauss points on
it, each evaluated on both pieces (the two sides of the crack there): as many points as
the spare slots hold, not the whole cover. The gap g = u_1 - u_0 (piece 1, right of the
line, less piece 0) has a normal part g_n = g . n (n from piece 0 to piece 1: positive
open) and a tangential one g_t = g . t. Closed faces, g_n < 0, carry the pressure
p = k_n (-g_n) and a friction traction from a return mapping on the tangential slip: the
trial tau = k_t (g_t - s) sticks where |tau| <= mu p' (mu = tan phi of the element's
material) and slides at |tau| = mu p' otherwise, the anchor slip s and the pressure p'
carried from the end of the previous step (:class:`History`, :func:`history`). The
friction's limit lags a step: within a step it does not depend on the pressure, so the
Newton tangent (:func:`tangent`: k_n n n^T on the closed points, k_t t t^T on the
sticking ones, the secant on the sliding ones) is symmetric (for CG); with the
pressure's coupling left out of a tangent instead, Newton diverges (a slipping face's
friction follows the huge normal stiffness, which nothing tangential resists). A block
sliding on a face has a steady pressure, so its friction is exact. k_n = k_t =
``penalty`` E / h (h the triangle's size): a closed face penetrates by p h / (penalty E).
Faces are paired point to point in the reference configuration (small slip, or slip
along a straight face).

With a ``fracture_energy`` G_f [J/m^2] the faces a growth event makes are cohesive
(Hillerborg's fictitious crack): an opening g_n > 0 is resisted by sigma = k_n g_n up to
the material's tensile strength t0 (at g0 = t0 / k_n), then by t0 (1 - (w - g0) / w_c),
w_c = 2 G_f / t0 (linear softening, the energy G_f a unit area), to zero: the crack is
then open for good. Unloading returns to the origin (the secant of the largest opening
w_max, carried in the :class:`History`), and Newton takes that secant as the tangent
(positive, symmetric). So a new crack takes its load over smoothly, and the opening
depends smoothly on t0 (a gradient to calibrate it by). The scene's initial cracks are
traction-free notches unless the rule makes them ``bonded`` (cohesive joints).
"""

import dataclasses
import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import elastic, topology


@dataclasses.dataclass(frozen=True)
class ContactRule:
    """Penalty ``penalty`` (k_n = penalty E / h [Pa/m]), ``points`` Gauss points on each
    cut chord, the Newton ``iterations`` a step with contact takes (at least); the
    ``fracture_energy`` G_f [J/m^2] of cohesive faces (None: a cut face carries no
    tension) and whether the initial cracks start ``bonded`` (cohesive) or open."""

    penalty: float = 100.0
    points: int = 2
    iterations: int = 8
    fracture_energy: float | None = None
    bonded: bool = False

    def __post_init__(self):
        if not (math.isfinite(self.penalty) and self.penalty > 0):
            raise ValueError(f"the contact penalty must be positive, got {self.penalty!r}")
        if self.points not in (1, 2, 3):
            raise ValueError(f"contact points per chord must be 1, 2 or 3, got {self.points!r}")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise ValueError(f"contact Newton iterations must be a positive integer, got {self.iterations!r}")
        energy = self.fracture_energy
        if energy is not None and not (math.isfinite(energy) and energy > 0):
            raise ValueError(f"the fracture energy must be positive [J/m^2], got {energy!r}")
        if self.bonded and energy is None:
            raise ValueError("bonded initial cracks need a fracture energy (their cohesion's)")


class History(NamedTuple):
    """Per contact point (element slots x points,): the anchor ``slip`` [m], the contact
    ``pressure`` [Pa] at the end of the last step, the largest ``opening`` w_max [m] and
    whether the faces are ``cohesive``."""

    slip: jax.Array
    pressure: jax.Array
    opening: jax.Array
    cohesive: jax.Array


def initial_history(topo: topology.Topology, rule: ContactRule, dtype) -> History:
    """The :class:`History` at t = 0: nothing in contact; cohesive wherever a growth event
    may cut (with a fracture energy) and on the initial cracks where they are bonded."""
    spare = topo.element_triangle[topo.cover_elements:]
    zero = jnp.zeros(spare.shape[0] * rule.points, dtype)
    initial = jnp.repeat(spare >= 0, rule.points)
    cohesive = jnp.full(zero.shape, rule.fracture_energy is not None) & (rule.bonded | ~initial)
    return History(zero, zero, zero, cohesive)


class Faces(NamedTuple):
    """Contact points (N = spare slots x points): ``sides`` the two pieces' :class:`Points`
    (0 then 1, each N), unit ``normal`` and ``tangent`` (N, 2), chord ``weight`` (N,) [m]
    (0 where the slot holds no cut), ``stiffness`` k_n (N,) [Pa/m], friction ``mu`` (N,),
    tensile ``strength`` t0 [Pa] and ``critical_opening`` w_c [m] of the cohesion (N,)
    (w_c = 0: none) and the :class:`History`."""

    sides: tuple
    normal: jax.Array
    tangent: jax.Array
    weight: jax.Array
    stiffness: jax.Array
    mu: jax.Array
    strength: jax.Array
    critical_opening: jax.Array
    history: History


@jax.named_scope("contact")
def faces(material, topo: topology.Topology, rule: ContactRule, history: History) -> Faces:
    """The contact points of every cut element of ``topo`` (traced; fixed size: one chord
    a spare slot) with their ``history``."""
    s, w = np.polynomial.legendre.leggauss(rule.points)
    C = topology.chords(topo, lambda length: (jnp.asarray(0.5 * (s + 1)), jnp.asarray(0.5 * w)))
    flat = lambda a: a.reshape((-1,) + a.shape[2:])  # noqa: E731
    each = lambda a: flat(jnp.repeat(a[:, None], rule.points, axis=1))  # noqa: E731  a slot's value, per point
    side0, side1 = (jax.tree.map(flat, side) for side in C.sides)
    t0 = each(material.t0[C.material])
    energy = 0.0 if rule.fracture_energy is None else rule.fracture_energy
    w_c = jnp.where(history.cohesive, 2.0 * energy / t0, 0.0)
    stiffness = each(rule.penalty * material.E[C.material] / C.h)
    mu = each(jnp.tan(material.phi[C.material]))
    return Faces((side0, side1), each(C.normal), each(C.tangent), side0.weight, stiffness, mu, t0, w_c,
                 history)


def gaps(model, F: Faces, u):
    """(g_n, g_t) (N,) [m]: the normal (positive open) and tangential jumps u_1 - u_0."""
    g = elastic.displacement(model, F.sides[1], u) - elastic.displacement(model, F.sides[0], u)
    return jnp.sum(g * F.normal, axis=1), jnp.sum(g * F.tangent, axis=1)


class Tractions(NamedTuple):
    """Per point: contact pressure p >= 0, cohesive traction sigma >= 0 (tension) and
    friction traction tau [Pa]; whether it is closed, whether it sticks, and the
    cohesion's secant sigma / g_n [Pa/m]."""

    pressure: jax.Array
    cohesion: jax.Array
    friction: jax.Array
    closed: jax.Array
    sticks: jax.Array
    secant: jax.Array


def _cohesion(F: Faces, g_n):
    """(sigma, secant): the cohesive traction at the opening g_n >= 0 on the secant of the
    largest opening w_max (the softening envelope's value there over w_max)."""
    k, t0, w_c = F.stiffness, F.strength, F.critical_opening
    w_max = jnp.maximum(g_n, F.history.opening)
    g0 = t0 / k
    softening = t0 * jnp.maximum(1.0 - (w_max - g0) / jnp.where(w_c > 0, w_c, 1.0), 0.0)
    envelope = jnp.where(w_max <= g0, k * w_max, softening)
    secant = jnp.where((w_max > 0) & (w_c > 0) & (F.weight > 0),
                       envelope / jnp.where(w_max > 0, w_max, 1.0), 0.0)
    secant = jnp.where(w_max <= g0, jnp.where((w_c > 0) & (F.weight > 0), k, 0.0), secant)
    return secant * jnp.maximum(g_n, 0.0), secant


def tractions(F: Faces, g_n, g_t) -> Tractions:
    """The penalty pressure, the cohesion and the return-mapped Coulomb traction (its limit
    from the last step's pressure) at gaps (g_n, g_t)."""
    closed = (g_n < 0) & (F.weight > 0)
    p = jnp.where(closed, -F.stiffness * g_n, 0.0)
    sigma, secant = _cohesion(F, g_n)
    trial = F.stiffness * (g_t - F.history.slip)
    limit = F.mu * F.history.pressure
    sticks = closed & (jnp.abs(trial) <= limit)
    tau = jnp.where(sticks, trial, jnp.where(closed, jnp.sign(trial) * limit, 0.0))
    return Tractions(p, sigma, tau, closed, sticks, secant)


def _spread(model, F: Faces, n_patches, vector):
    """The generalised forces (n_patches, k) of point forces ``vector`` (N, 2) [N/m]
    applied to piece 1 and, reversed, to piece 0 (the virtual work on the gap)."""
    return (elastic.nodal_force(model, F.sides[1], vector, n_patches)
            - elastic.nodal_force(model, F.sides[0], vector, n_patches))


@jax.named_scope("contact")
def force(model, F: Faces, u):
    """The contact forces' contribution to the residual, d(contact energy)/du (n_patches,
    k) [N/m]: (sigma - p) n + tau t on the gap, times each point's weight."""
    T = tractions(F, *gaps(model, F, u))
    normal = T.cohesion - T.pressure
    vector = F.weight[:, None] * (normal[:, None] * F.normal + T.friction[:, None] * F.tangent)
    return _spread(model, F, u.shape[0], vector)


def _stiffness(model, F: Faces, u):
    """(k_n, k_t) (N,) [N/m^2] of the tangent at u, each point's weight in."""
    g_n, g_t = gaps(model, F, u)
    T = tractions(F, g_n, g_t)
    kn = F.weight * jnp.where(T.closed, F.stiffness, T.secant)
    drift = jnp.abs(g_t - F.history.slip)
    secant = jnp.abs(T.friction) / jnp.where(drift > 0, drift, 1.0)
    kt = F.weight * jnp.where(T.sticks, F.stiffness, jnp.where(T.closed & (drift > 0), secant, 0.0))
    return kn, kt


@jax.named_scope("contact")
def tangent(model, F: Faces, u):
    """``(w -> K_c w, blocks)``: the contact stiffness at u, k_n n n^T on the closed
    points, the cohesion's secant n n^T on the open ones, k_t t t^T on the sticking ones
    and the secant tau / (g_t - s) t t^T on the sliding ones (symmetric; the secant makes
    each Newton iteration minimise a majorant of the friction's Huber-like energy, so that
    stick-slip does not cycle), and its patch-diagonal blocks (n_patches, k, k) for the
    block preconditioner (the penalty is far stiffer than the elements)."""
    kn, kt = _stiffness(model, F, u)

    def apply(w):
        wn, wt = gaps(model, F, w)
        return _spread(model, F, w.shape[0], (kn * wn)[:, None] * F.normal + (kt * wt)[:, None] * F.tangent)

    D = (kn[:, None, None] * F.normal[:, :, None] * F.normal[:, None, :]
         + kt[:, None, None] * F.tangent[:, :, None] * F.tangent[:, None, :])  # (N, 2, 2)
    k = model.dofs_per_patch
    blocks = jnp.zeros((u.shape[0], k, k), u.dtype)
    units = jnp.eye(3 * k, dtype=u.dtype).reshape(3 * k, 3, k)
    for side in F.sides:
        local = eqx.tree_at(lambda P: P.patches, side, jnp.broadcast_to(jnp.arange(3), side.patches.shape))
        J = jax.vmap(elastic.displacement, in_axes=(None, None, 0))(model, local, units)  # (3k, N, 2)
        J = J.reshape(3, k, -1, 2).transpose(2, 0, 3, 1)  # (N, 3, 2, k): d u(x) / d U[corner]
        blocks = blocks.at[side.patches].add(jnp.einsum("nadi,nde,naej->naij", J, D, J))
    return apply, blocks


@jax.named_scope("contact")
def history(model, F: Faces, u) -> History:
    """The :class:`History` after a step ending at u: the anchor slip the tangential gap
    less the elastic part tau / k_t (all of it where the faces are open), the pressure,
    the largest opening; 0 on slots not cut, so that a cut starts from its own gap, zero."""
    g_n, g_t = gaps(model, F, u)
    T = tractions(F, g_n, g_t)
    anchor = jnp.where(T.sticks, F.history.slip, g_t - T.friction / F.stiffness)
    cut = F.weight > 0
    opening = jnp.maximum(F.history.opening, g_n)
    return History(jnp.where(cut, anchor, 0.0), jnp.where(cut, T.pressure, 0.0), jnp.where(cut, opening, 0.0),
                   F.history.cohesive)


@jax.named_scope("contact")
def penetration(F: Faces, history: History):
    """The deepest interpenetration of closed faces [m] at the end of the step ``history``
    was taken at (p / k_n; 0 where none)."""
    return jnp.max(history.pressure / F.stiffness, initial=0.0)
