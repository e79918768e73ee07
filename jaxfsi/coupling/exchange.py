"""What passes between the fluid and the solid each step (paper section 4): the fluid's
last loads on the solid, the virtual particles moved with the solid, the added mass and
impedance the solid's step takes implicitly, and the bookkeeping of the solid's energy
against the work the fluid does on it.

The staggered step: the loads the fluid's last rate evaluation left at the virtual
particles drive the solid's implicit step (:func:`solid_load`); the virtual particles
follow the solid (:func:`follow`); the fluid then advances against them, and what its
step left on their rows becomes the next loads (:func:`next_loads`).
"""

import dataclasses
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Scalar

from ..errors import Failure
from ..nmm import elastic, fracturing
from ..nmm import step as nmm_step
from ..nmm.scene import Solid
from ..sph import step as sph_step
from ..sph.walls import WallState
from . import virtual
from .virtual import Interface, Loads


class Exchange(NamedTuple):
    """The coupling's state: the :class:`Loads` the fluid's last rate evaluation left at
    the virtual particles and the generalised force (n_patches, k) the solid felt in the
    last step (the work weighs a step's two ends (1 - gamma, gamma))."""

    loads: Loads
    felt: Float[Array, "n_patches k"]


class Record(NamedTuple):
    """Per step: the change of the solid's energy with the fluid layer it carries [J/m], the work of the
    load it solved with [J/m], the point loads (nv, 2) [N/m] on the solid, their sum (2,)
    and the sum (2,) of the reactions of the fluid's pair forces on the virtual particles."""

    energy_change: Scalar
    work: Scalar
    virtual_load: Float[Array, "n_virtual 2"]
    load: Float[Array, "2"]
    reaction: Float[Array, "2"]


def virtual_rows(iface: Interface, wall: WallState) -> WallState:
    """The solid's boundary particles: the last ``n_virtual`` wall rows."""
    return jax.tree.map(lambda a: a[-iface.n_virtual:], wall)


def loads_of(iface: Interface, boundary: sph_step.Boundary) -> Loads:
    """The :class:`Loads` at the virtual particles among the fluid's boundary rows."""
    return Loads(boundary.pressure[-iface.n_virtual:], boundary.reaction[-iface.n_virtual:])


def _with_acceleration(iface: Interface, wall: WallState, a) -> WallState:
    return wall._replace(a=wall.a.at[-iface.n_virtual:].set(a))


def with_matrices(fluid: sph_step.Fluid, solid: Solid, iface: Interface, params) -> Interface:
    """The interface with its added mass: the fluid mass per boundary particle that its
    pressure law (Adami's moving-wall term, eq. 27, hydrostatic wall models) moves with the
    particle's normal acceleration, measured at t = 0 as minus the change of the load on
    the solid per unit normal acceleration (a forward derivative), so that the staggered
    step takes it implicitly (:func:`jaxfsi.nmm.dynamics.newmark_step`); and, where the
    interface asks for it (``interface_impedance``), the fluid's acoustic impedance on the
    boundary (:func:`virtual.impedance`), taken implicitly too."""
    S = fluid.structure
    model, n_elements = solid.structure.model, solid.elements.shape[0]
    if iface.interface_impedance:
        length = S.walls.boundary_length(iface.size, S.dx, S.spec.r_cut)
        iface = dataclasses.replace(iface, impedance=virtual.impedance(model, iface, params.rho0, params.c0,
                                                                       length, n_elements))
    if not S.walls.hydrostatic:
        return iface
    normal = iface.normal0

    def load(a):
        wall = _with_acceleration(iface, fluid.wall, a)
        boundary = sph_step.initial_state(fluid, params, wall)[1]
        return iface.load_model.forces(virtual_rows(iface, wall), loads_of(iface, boundary))

    _, change = jax.jvp(load, (jnp.zeros_like(normal),), (normal,))
    mass = jnp.maximum(-jnp.sum(change * normal, axis=1), 0.0)
    return dataclasses.replace(iface, added_mass=virtual.added_mass(model, iface, mass, n_elements))


def in_pieces(solid: Solid, iface: Interface, state: nmm_step.SolidState) -> Interface:
    """The interface in the solid's current pieces (:func:`virtual.in_pieces`): a
    cracking solid's feet moved into the pieces its cuts have made and its crack-face
    rows on the cut chords; unchanged otherwise."""
    if state.fracture is None:
        return iface
    return virtual.in_pieces(solid.structure.model, iface, state.fracture.topology, state.motion.u)


def solid_load(solid: Solid, iface: Interface, wall: WallState, loads: Loads, state: nmm_step.SolidState):
    """The generalised force (n_patches, k) of the fluid on the solid and the point forces
    (nv, 2) [N/m] it is made of at the virtual rows of ``wall``, by the load model."""
    forces = iface.load_model.forces(virtual_rows(iface, wall), loads)
    pieces = in_pieces(solid, iface, state)
    return virtual.generalised_force(solid.structure.model, pieces, forces, solid.structure.n_patches), forces


def initial(fluid: sph_step.Fluid, solid: Solid, iface: Interface, params, dt):
    """A coupled start: the fluid's loads at t = 0 on the solid's initial state (its
    acceleration from (M + M_a) a0 = f - f_int(u0)), and the fluid's rates again where the
    boundary particles' acceleration matters (an added mass). Returns ``(fluid state,
    wall, solid state, exchange)``."""
    wall = fluid.wall
    state, boundary = sph_step.initial_state(fluid, params, wall)
    pieces = virtual.initial_pieces(solid, iface)
    forces = iface.load_model.forces(virtual_rows(iface, wall), loads_of(iface, boundary))
    force = virtual.generalised_force(solid.structure.model, pieces, forces, solid.structure.n_patches)
    solid_state = nmm_step.initial_state(solid, params.solid, dt, force, iface.added_mass)
    if iface.added_mass is not None:
        a = elastic.displacement(solid.structure.model, iface.points, solid_state.motion.a)
        wall = _with_acceleration(iface, wall, a)
        state, boundary = sph_step.initial_state(fluid, params, wall)
    # (M + M_a) a0 + f_int(u0) = felt
    return state, wall, solid_state, Exchange(loads_of(iface, boundary), force)


def follow(solid: Solid, iface: Interface, wall: WallState, state: nmm_step.SolidState) -> WallState:
    """``wall`` with its virtual rows moved to where the solid's ``state`` puts them (rigid
    rows unchanged)."""
    motion = state.motion
    moved = virtual.virtual_wall(solid.structure.model, in_pieces(solid, iface, state), motion.u, motion.v,
                                 motion.a)
    return jax.tree.map(lambda a, b: a.at[-iface.n_virtual:].set(b), wall, moved)


def felt(solid: Solid, iface: Interface, extra, old: nmm_step.SolidState, new: nmm_step.SolidState):
    """The load the solid's step solved with, (M + M_a) a1 + f_int(u1) = felt: the
    fluid's ``extra`` plus M_a a0, less Z (v1 - v0)."""
    out = extra
    if iface.added_mass is not None:
        out = extra + elastic.apply_elements(iface.added_mass, solid.elements, old.motion.a)
    if iface.impedance is not None:
        out = out - elastic.apply_elements(iface.impedance, solid.elements, new.motion.v - old.motion.v)
    return out


def record(solid: Solid, material, constants: nmm_step.Constants, iface: Interface, exchange: Exchange,
           old: nmm_step.SolidState, new: nmm_step.SolidState, forces, felt_now) -> Record:
    """The step's :class:`Record`: the solid's energy change against
    the work of the load it solved with (Newmark's velocity update weighs the two ends'
    accelerations (1 - gamma, gamma)), the point loads and the reactions."""
    def energy(s):  # a cracking solid's on its own topology
        body = solid if s.fracture is None else fracturing.view(solid, s.fracture)
        return nmm_step.carried_energy(body, material, s.motion, constants.system, iface.added_mass,
                                       constants.loads)

    gamma = solid.structure.scheme.gamma
    u0, u1 = old.motion.u, new.motion.u
    return Record(energy(new) - energy(old),
                  jnp.sum(((1 - gamma) * exchange.felt + gamma * felt_now) * (u1 - u0)),
                  forces, jnp.sum(forces, axis=0), jnp.sum(exchange.loads.reaction, axis=0))


def next_loads(iface: Interface, fluid: sph_step.Fluid, params, boundary: sph_step.Boundary, last: Loads,
               dt) -> Loads:
    """The loads the fluid's step left at the virtual particles: with reaction loads the
    virtual rows take the momentum of the keep-out's push; relaxed, w new + (1 - w) last."""
    loads = loads_of(iface, boundary)
    if iface.load_model.takes_pushes:
        S = fluid.structure
        impulse = (params.rho0 * fluid.volume)[:, None] * boundary.pushed / dt
        first_row = S.n_wall - iface.n_virtual
        # the virtual rows' momentum; the rigid rows' dropped
        rows = jnp.where(boundary.row >= first_row, boundary.row - first_row, iface.n_virtual)
        loads = loads._replace(reaction=loads.reaction.at[rows].add(-impulse, mode="drop"))
    if iface.load_relaxation != 1.0:
        w = iface.load_relaxation
        loads = jax.tree.map(lambda new, old: w * new + (1.0 - w) * old, loads, last)
    return loads


def driven(solid: Solid, params, t):
    """``params`` with the fluid's gravity at time t [s] under the coupled solid's drive
    (:class:`~jaxfsi.nmm.scene.SolidStructure`): g (1 + load_ramp t), less the supports'
    horizontal acceleration a_g(t) (the tank moves with them; the run is in their frame)."""
    D = solid.structure
    if not (D.load_ramp or D.ground[0]):
        return params
    gravity = params.gravity * D.load_factor(t)
    if D.ground[0]:
        a_g = D.ground_acceleration(t)
        gravity = gravity - jnp.stack([a_g, 0.0 * a_g])
    return eqx.tree_at(lambda p: p.gravity, params, gravity)


def runaway(fluid: sph_step.Fluid, iface: Interface, wall: WallState, state: nmm_step.SolidState):
    """The status bits of a solid that blew up: non-finite, or a boundary particle flung
    farther outside the fluid's domain than the domain's size."""
    S = fluid.structure
    lo, hi = jnp.asarray(S.lower), jnp.asarray(S.upper)
    x = wall.x[-iface.n_virtual:]
    far = jnp.any((x < 2 * lo - hi) | (x > 2 * hi - lo))
    nonfinite = ~jnp.all(jnp.isfinite(state.motion.u))
    return Failure.SOLID_NONFINITE.where(nonfinite) | Failure.SOLID_RUNAWAY.where(far)
