"""The composed step: one pure function of ``(parts, params, constants, state)`` that
advances every part a scene has (paper section 4's staggered coupling where it has both).

:func:`init` builds what depends on the parameters and stays fixed through a run (the
solid's Newmark system, the interface's added mass and impedance), :func:`initial_state`
the state at t = 0 (:func:`start` both), :func:`step` one step. A part the scene lacks
is not traced (Python branching on the static structure).
"""

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .coupling import exchange
from .coupling.virtual import Interface
from .errors import Failure, Status, flag
from .nmm import step as nmm_step
from .nmm.elastic import Material
from .params import Params
from .scene import Parts, Scene
from .sph import step as sph_step
from .sph.walls import WallState


class State(NamedTuple):
    """The fluid's particles, every boundary row (rigid walls, then a coupled solid's
    virtual particles), the solid's state, what the coupling carries between steps (any
    of these None where the scene lacks the part), the guards, the step count and time."""

    fluid: sph_step.FluidState | None
    wall: WallState | None
    solid: nmm_step.SolidState | None
    exchange: exchange.Exchange | None
    status: Status
    step: Int[Array, ""]
    t: Float[Array, ""]


class Record(NamedTuple):
    """Per step: time t [s], each fluid observer's value by name, the solid's
    :class:`~jaxfsi.nmm.step.Record` and the coupling's :class:`~jaxfsi.coupling.exchange.Record`."""

    t: Float[Array, ""]
    observers: dict
    solid: nmm_step.Record | None
    interface: exchange.Record | None


class Constants(NamedTuple):
    """What :func:`init` builds once a run: the solid's :class:`~jaxfsi.nmm.step.Constants`
    and the interface with its added mass and impedance."""

    solid: nmm_step.Constants | None
    interface: Interface | None


def solid_params(parts: Parts, params: Params | Material) -> Material:
    """The solid's material: a coupled scene's ``params.solid``, a solid alone's ``params``."""
    return params if parts.fluid is None else params.solid


def init(scene: Scene, params: Params | Material) -> Constants:
    """The run's :class:`Constants`."""
    dt = scene.parts.time_step()
    iface, solid = scene.interface, None
    if iface is not None:
        iface = exchange.with_matrices(scene.fluid, scene.solid, iface, params)
    if scene.solid is not None:
        added, impedance = (None, None) if iface is None else (iface.added_mass, iface.impedance)
        solid = nmm_step.init(scene.solid, solid_params(scene.parts, params), dt, added, impedance)
    return Constants(solid, iface)


def initial_state(scene: Scene, params: Params | Material, constants: Constants | None = None) -> State:
    """The state at t = 0: the fluid's density from its initial pressure (eq. 7) and its
    rates once; a solid's initial state, under the fluid's initial loads where coupled
    (``constants``: the run's :func:`init`, built here when None)."""
    constants = init(scene, params) if constants is None else constants
    dt = scene.parts.time_step()
    fluid = solid = coupled = None
    wall = None if scene.fluid is None else scene.fluid.wall
    if constants.interface is not None:
        iface = constants.interface
        fluid, wall, solid, coupled = exchange.initial(scene.fluid, scene.solid, iface, params, dt)
    else:
        if scene.fluid is not None:
            fluid = sph_step.initial_state(scene.fluid, params, wall)[0]
        if scene.solid is not None:
            solid = nmm_step.initial_state(scene.solid, params, dt)
    t = jnp.zeros((), dt.dtype)
    return State(fluid, wall, solid, coupled, sph_step.initial_status(fluid), jnp.int32(0), t)


def start(scene: Scene, params: Params | Material) -> tuple[Constants, State]:
    """The run's :func:`init` and :func:`initial_state` together (one program to compile)."""
    constants = init(scene, params)
    return constants, initial_state(scene, params, constants)


def _coupled_solid(parts: Parts, params, constants: Constants, state: State, t):
    """The solid's implicit step under the fluid's last loads, the virtual particles moved
    with it: ``(solid state, wall, felt load, solid record, interface record)``."""
    solid, iface, material = parts.solid, constants.interface, params.solid
    extra, forces = exchange.solid_load(solid, iface, state.wall, state.exchange.loads, state.solid)
    new, record = nmm_step.step(solid, material, constants.solid, state.solid, t, parts.time_step(), extra,
                                iface.added_mass, iface.impedance)
    wall = exchange.follow(solid, iface, state.wall, new)
    felt = exchange.felt(solid, iface, extra, state.solid, new)
    interface = exchange.record(solid, material, constants.solid, iface, state.exchange, state.solid, new,
                                forces, felt)
    return new, wall, felt, record._replace(energy=None), interface


def step(parts: Parts, params: Params | Material, constants: Constants, state: State) -> tuple[State, Record]:
    """One step to t + dt: the fluid's last loads drive the solid's implicit step, the
    virtual particles follow the solid, the fluid advances against them, then the guards
    and the observers. Returns ``(state, record)``."""
    fluid, solid, iface, dt = parts.fluid, parts.solid, constants.interface, parts.time_step()
    n, t = state.step + 1, state.t + dt
    wall, status, coupled, observed = state.wall, state.status, state.exchange, {}
    new_solid, solid_record, interface_record = state.solid, None, None
    if iface is not None:
        coupled_solid = _coupled_solid(parts, params, constants, state, t)
        new_solid, wall, felt, solid_record, interface_record = coupled_solid
        params = exchange.driven(solid, params, t)
    elif solid is not None:
        new_solid, solid_record = nmm_step.step(solid, params, constants.solid, state.solid, t, dt)
        status = flag(status, Failure.SOLID_NONFINITE.where(~jnp.all(jnp.isfinite(new_solid.motion.u))), n)
    new_fluid = state.fluid
    if fluid is not None:
        new_fluid, status, boundary = sph_step.step(fluid, params, state.fluid, status, wall, dt, n)
        observed = sph_step.observe(fluid, params, new_fluid)
    if iface is not None:
        loads = exchange.next_loads(iface, fluid, params, boundary, state.exchange.loads, dt)
        coupled = exchange.Exchange(loads, felt)
        status = flag(status, exchange.runaway(fluid, iface, wall, new_solid), n)
    new = State(new_fluid, wall, new_solid, coupled, status, n, t)
    return new, Record(t, observed, solid_record, interface_record)
