"""Build the step a scene needs, scan it, guard it, and summarise the run.

``step`` is one pure function of ``(params, state, dt)`` assembled from the parts the
scene's static structure uses (Python branching at trace time: no walls means no wall
code). :func:`rollout` is the pure, differentiable run (nested ``lax.scan`` with
``jax.checkpoint``); :func:`simulate` is the host driver: chunks of ``save_every``
steps, error checks once per chunk, frames, progress, ``summary``.
"""

import dataclasses
import functools
import math
import sys
import time
import warnings
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import compiles, coupling
from . import params as params_mod
from .nmm import elastic, fracturing
from .nmm import run as nmm_run
from .nmm.run import SolidScene
from .params import Params
from .scan import checkpointed_scan
from .scene import Scene, Structure
from .sph import eos, fluid, neighbors, walls
from .sph.walls import WallState

EXCLUSION_CAUSES = ("left_domain", "density", "speed")
NONFINITE_FIELDS = ("position", "velocity", "density")
SOLID_NONFINITE = 1 << len(NONFINITE_FIELDS)  # the status bit of a non-finite solid
SOLID_RUNAWAY = SOLID_NONFINITE << 1  # a boundary particle farther outside the domain than its size
FLUID_LOST = SOLID_RUNAWAY << 1  # more than Structure.max_excluded_fraction of the fluid excluded


class FluidState(NamedTuple):
    """Fluid particles: x (nf, 2) [m], v (nf, 2) [m/s], rho (nf,) [kg/m^3], active (nf,)
    bool, and the rates last evaluated, dv_dt [m/s^2] and drho_dt [kg/m^3/s]."""

    x: jax.Array
    v: jax.Array
    rho: jax.Array
    active: jax.Array
    dv_dt: jax.Array
    drho_dt: jax.Array


class Status(NamedTuple):
    """Guards: particles excluded per cause (3,), non-finite field bits, the first step
    where a non-finite value appeared and the first where a neighbour capacity overflowed
    (-1: none)."""

    excluded: jax.Array
    nonfinite: jax.Array
    nonfinite_step: jax.Array
    overflow_step: jax.Array


class State(NamedTuple):
    """The fluid, the boundary particles (rigid, then virtual), the neighbour list, the
    guards, the step count and time; in a coupled scene, the solid's state, the loads
    the fluid's last rate evaluation left at the virtual particles and the generalised
    force (n_patches, k) the solid felt in the last step (the work weighs a step's two
    ends (1 - gamma, gamma))."""

    fluid: FluidState
    wall: WallState | None
    neighbors: neighbors.NeighborList
    status: Status
    step: jax.Array
    t: jax.Array
    solid: nmm_run.State | None = None
    loads: coupling.Loads | None = None
    felt: jax.Array | None = None


class SimulationError(RuntimeError):
    """A run blew up (non-finite values); the message names the step and the quantity."""


def _all_positions(S: Structure, x_f, wall):
    return x_f if S.n_wall == 0 else jnp.concatenate([x_f, wall.x])


def _all_active(S: Structure, active_f, wall):
    """The active rows: the fluid's, and the boundary particles that stand for something
    (a crack face's are of no size until it opens: :mod:`jaxfsi.coupling`)."""
    return active_f if S.n_wall == 0 else jnp.concatenate([active_f, wall.size > 0])


def _is_fluid(S: Structure):
    return jnp.arange(S.n_fluid + S.n_wall) < S.n_fluid


def _particles(S: Structure, params, x_f, v_f, rho_f, active_f, volume_f, wall, idx_wall):
    """All rows (fluid, then wall with the wall model's pressure and density)."""
    p_f = eos.pressure(rho_f, params.rho0, params.c0)
    m_f = params.rho0 * volume_f
    zero = jnp.zeros_like(p_f)
    if S.n_wall == 0:
        return fluid.Particles(x_f, v_f, rho_f, p_f, m_f, active_f, _is_fluid(S), 0.0 * x_f, zero,
                               zero, zero)
    p_w = S.walls.pressure(S.kernel, S.h, params, wall, x_f, p_f, rho_f, active_f, idx_wall,
                           acceleration=wall.a)
    rho_w = S.walls.density(params, p_w)
    cat = jnp.concatenate
    if S.walls.surface:
        m_w, length = jnp.zeros_like(p_w), cat([zero, wall.size])
    else:
        m_w, length = rho_w * wall.size, jnp.zeros(S.n_fluid + S.n_wall, p_f.dtype)
    return fluid.Particles(
        cat([x_f, wall.x]), cat([v_f, wall.v]), cat([rho_f, rho_w]), cat([p_f, p_w]),
        cat([m_f, m_w]), _all_active(S, active_f, wall), _is_fluid(S), cat([0.0 * x_f, wall.normal]),
        length, cat([zero, wall.depth]), cat([zero, wall.reach]),
    )


def _rates(S: Structure, params, volume_f, wall, active_f, nbr, x_f, v_f, rho_f):
    """Refresh the neighbour list at x_f, then the fluid rates (eqs. 5-6): ``(nbr, rates,
    loads)``, the :class:`fluid.Rates` (their crossings at x_f included where there are
    walls) and in a coupled scene the :class:`coupling.Loads` at the virtual particles
    (else None)."""
    nbr = neighbors.update(S.spec, nbr, _all_positions(S, x_f, wall), _all_active(S, active_f, wall),
                           _is_fluid(S))
    P = _particles(S, params, x_f, v_f, rho_f, active_f, volume_f, wall, nbr.idx[S.n_fluid:])
    out = fluid.rates(S.kernel, S.h, params, P, nbr.idx[:S.n_fluid], delta_sph=S.delta_sph,
                      artificial_viscosity=S.artificial_viscosity,
                      surface_walls=S.n_wall > 0 and S.walls.surface,
                      spacing=S.dx if S.n_wall else None, reactions=S.n_virtual > 0)
    if not S.n_virtual:
        return nbr, out, None
    return nbr, out, coupling.Loads(P.p[-S.n_virtual:], out.reaction[-S.n_virtual:])


def _start(scene: Scene, params, wall):
    """The fluid at t = 0 (density from the initial pressure, eq. 7), its neighbour list
    and its rates against ``wall``: ``(fluid state, neighbours, loads)``."""
    S = scene.structure
    rho = eos.density(scene.fluid_p, params.rho0, params.c0)
    active = jnp.ones(S.n_fluid, bool)
    nbr = neighbors.build(S.spec, _all_positions(S, scene.fluid_x, wall), _all_active(S, active, wall),
                          _is_fluid(S))
    nbr, out, loads = _rates(S, params, scene.fluid_volume, wall, active, nbr, scene.fluid_x,
                             scene.fluid_v, rho)
    return FluidState(scene.fluid_x, scene.fluid_v, rho, active, out.dv, out.drho), nbr, loads


def _with_wall_acceleration(S: Structure, wall, a):
    return wall._replace(a=wall.a.at[-S.n_virtual:].set(a))


def coupled_interface(scene: Scene, params: Params) -> coupling.Interface:
    """The scene's interface with its added mass: the fluid mass per boundary particle
    that its pressure law (Adami's moving-wall term, eq. 27, hydrostatic wall models)
    moves with the particle's normal acceleration, measured at t = 0 as minus the change
    of the load on the solid per unit normal acceleration (a forward derivative), so that
    the staggered step takes it implicitly (:func:`jaxfsi.nmm.dynamics.newmark_step`);
    and, where the scene asks for it (``interface_impedance``), the fluid's acoustic
    impedance on the boundary (:func:`jaxfsi.coupling.impedance`), taken implicitly too."""
    S, iface = scene.structure, scene.interface
    model, n_elements = scene.solid.structure.model, scene.solid.elements.shape[0]
    if S.interface_impedance:
        length = S.walls.boundary_length(iface.size, S.dx, S.spec.r_cut)
        iface = dataclasses.replace(iface, impedance=coupling.impedance(model, iface, params.rho0, params.c0,
                                                                        length, n_elements))
    if not S.walls.hydrostatic:
        return iface
    normal = iface.normal0

    def load(a):
        wall = _with_wall_acceleration(S, scene.wall, a)
        return coupling.solid_forces(S.load_model, _virtual_rows(S, wall), _start(scene, params, wall)[2])

    _, change = jax.jvp(load, (jnp.zeros_like(normal),), (normal,))
    mass = jnp.maximum(-jnp.sum(change * normal, axis=1), 0.0)
    return dataclasses.replace(iface, added_mass=coupling.added_mass(model, iface, mass, n_elements))


def initial_state(scene: Scene, params: Params, iface: coupling.Interface | None = None) -> State:
    """State at t = 0: density from the initial pressure (eq. 7), rates evaluated once; a
    coupled solid starts from its scene's state under the initial fluid loads, its
    acceleration from (M + M_a) a0 = f - f_int(u0) (``iface``: from
    :func:`coupled_interface`, found when None), and the boundary particles and the
    fluid's rates see that acceleration."""
    S = scene.structure
    wall = scene.wall
    f, nbr, loads = _start(scene, params, wall)
    solid = None
    if S.n_virtual:
        iface = coupled_interface(scene, params) if iface is None else iface
        pieces = coupling.initial_pieces(scene.solid, iface)
        force = _interface_force(S, scene.solid, pieces, _virtual_rows(S, wall), loads)[0]
        solid = nmm_run.initial_state(scene.solid, params.solid, force, iface.added_mass)
        if iface.added_mass is not None:
            a = elastic.displacement(scene.solid.structure.model, iface.points, solid.solid.a)
            wall = _with_wall_acceleration(S, wall, a)
            f, nbr, loads = _start(scene, params, wall)
    overflow = jnp.where(nbr.error != 0, 0, -1).astype(jnp.int32)
    status = Status(jnp.zeros(3, jnp.int32), jnp.int32(0), jnp.int32(-1), overflow)
    felt = force if S.n_virtual else None  # (M + M_a) a0 + f_int(u0) = felt
    return State(f, wall, nbr, status, jnp.int32(0), jnp.zeros((), scene.fluid_x.dtype), solid, loads, felt)


def _virtual_rows(S: Structure, wall):
    """The solid's boundary particles: the last ``n_virtual`` wall rows."""
    return jax.tree.map(lambda a: a[-S.n_virtual:], wall)


def _interface_force(S: Structure, solid, iface, virtual, loads):
    """The generalised force of the fluid on the solid (n_patches, k) and the point forces
    (nv, 2) [N/m] it is made of at the ``virtual`` rows, by the scene's load model."""
    forces = coupling.solid_forces(S.load_model, virtual, loads)
    model = solid.structure.model
    return coupling.generalised_force(model, iface, forces, solid.structure.n_patches), forces


def _first(recorded, happened, step):
    """The first step something happened at: ``recorded`` (-1 until then), else ``step``
    where ``happened``."""
    return jnp.where((recorded < 0) & happened, step, recorded)


def _guard(S: Structure, params, f_old: FluidState, f_new: FluidState, status: Status, step):
    """Exclude particles that left the domain, whose density left its bounds or that moved
    more than ``max_cells_per_step`` cells (DualSPHysics' rules); flag non-finite values."""
    lo, hi = jnp.asarray(S.lower), jnp.asarray(S.upper)
    left = jnp.any((f_new.x < lo) | (f_new.x > hi), axis=1)
    rmin, rmax = S.density_bounds
    bad_rho = (f_new.rho < rmin * params.rho0) | (f_new.rho > rmax * params.rho0)
    moved = jnp.sqrt(jnp.sum((f_new.x - f_old.x) ** 2, axis=1))
    fast = moved > S.max_cells_per_step * S.spec.cell_size
    a = f_old.active
    causes = jnp.stack([a & left, a & ~left & bad_rho, a & ~left & ~bad_rho & fast])
    active = a & ~jnp.any(causes, axis=0)
    keep = active[:, None]
    x = jnp.where(keep, f_new.x, f_old.x)
    v = jnp.where(keep, f_new.v, 0.0)
    rho = jnp.where(active, f_new.rho, f_old.rho)
    bits = [jnp.any(active[:, None] & ~jnp.isfinite(q.reshape(q.shape[0], -1)))
            for q in (f_new.x, f_new.v, f_new.rho)]
    nonfinite = sum(jnp.where(b, 1 << k, 0) for k, b in enumerate(bits)).astype(jnp.int32)
    excluded = status.excluded + jnp.sum(causes, axis=1).astype(jnp.int32)
    lost = jnp.sum(excluded) > S.max_excluded_fraction * S.n_fluid  # a flow that blew up or left
    nonfinite = nonfinite | jnp.where(lost, FLUID_LOST, 0).astype(jnp.int32)
    status = status._replace(excluded=excluded, nonfinite=status.nonfinite | nonfinite,
                             nonfinite_step=_first(status.nonfinite_step, nonfinite > 0, step))
    return f_new._replace(x=x, v=v, rho=rho, active=active), status


def _observe(S: Structure, params, f: FluidState):
    p = eos.pressure(f.rho, params.rho0, params.c0)
    return {name: obs(S.kernel, S.h, params, f.x, f.v, f.rho, p, f.active)
            for name, obs in S.observers}


def _in_pieces(solid, iface, solid_state):
    """The interface in the solid's current pieces (:func:`jaxfsi.coupling.in_pieces`): a
    cracking solid's feet moved into the pieces its cuts have made and its crack-face
    rows on the cut chords; unchanged otherwise."""
    if solid_state.fracture is None:
        return iface
    topo = solid_state.fracture.topology
    return coupling.in_pieces(solid.structure.model, iface, topo, solid_state.solid.u)


def _driven(solid, params, t):
    """``params`` with the fluid's gravity at time t [s] under the coupled solid's drive
    (:class:`~jaxfsi.nmm.run.SolidStructure`): g (1 + load_ramp t), less the supports'
    horizontal acceleration a_g(t) (the tank moves with them; the run is in their frame)."""
    D = None if solid is None else solid.structure
    if D is None or not (D.load_ramp or D.ground[0]):
        return params
    gravity = params.gravity * D.load_factor(t)
    if D.ground[0]:
        a_g = D.ground_acceleration(t)
        gravity = gravity - jnp.stack([a_g, 0.0 * a_g])
    return eqx.tree_at(lambda p: p.gravity, params, gravity)


def _solid_step(S: Structure, material, solid, iface, state: State, dt, prebuilt):
    """The NMM implicit step under the fluid's loads, then the virtual particles moved to
    the solid (rigid wall rows unchanged); ``material``: the solid's (``params.solid``).
    Returns ``(solid state, wall, felt force, record)``."""
    old = _virtual_rows(S, state.wall)
    extra, forces = _interface_force(S, solid, _in_pieces(solid, iface, state.solid), old, state.loads)
    # the scene's own loads, once for the step and both energies (a cracking solid's follow its cuts)
    loads = nmm_run.scene_loads(solid, material) if state.solid.fracture is None else None
    new, rec = nmm_run.step(solid, material, state.solid, dt, prebuilt, extra_force=extra,
                            added=iface.added_mass, impedance=iface.impedance, loads=loads)
    virtual = coupling.virtual_wall(solid.structure.model, _in_pieces(solid, iface, new), new.solid.u,
                                    new.solid.v, new.solid.a)
    wall = jax.tree.map(lambda a, b: a.at[-S.n_virtual:].set(b), state.wall, virtual)
    u0, u1 = state.solid.solid.u, new.solid.u
    model = solid.structure.model
    # the step solves (M + M_a) a1 + f_int(u1) = felt, the fluid's load plus M_a a0 less Z (v1 - v0)
    felt = extra
    if iface.added_mass is not None:
        felt = extra + elastic.apply_elements(iface.added_mass, solid.elements, state.solid.solid.a)
    if iface.impedance is not None:
        dv = new.solid.v - state.solid.solid.v
        felt = felt - elastic.apply_elements(iface.impedance, solid.elements, dv)

    def energy(s):  # a cracking solid's on its own topology (s: the run's state)
        body = solid if s.fracture is None else fracturing.view(solid, s.fracture)
        return nmm_run.carried_energy(body, material, s.solid, prebuilt, iface.added_mass, loads)

    gamma = solid.structure.scheme.gamma

    stress = elastic.stress(model, material, solid.probes, u1)
    record = {"solid_probes": rec.probes,
              "solid_probe_stress": jnp.stack([stress[:, 0, 0], stress[:, 1, 1], stress[:, 0, 1]], axis=1),
              # the step's change of the solid's energy (with the fluid layer M_a it carries),
              # bounded by the fluid's work
              "solid_energy_change": energy(new) - energy(state.solid),
              # weighted as Newmark's velocity update weighs the two ends' accelerations
              "interface_work": jnp.sum(((1 - gamma) * state.felt + gamma * felt) * (u1 - u0)),
              "cg_iterations": rec.info.cg_iterations, "cg_residual": rec.info.cg_residual,
              "cg_converged": rec.info.converged, "virtual_load": forces,
              "interface_load": jnp.sum(forces, axis=0),
              "interface_reaction": jnp.sum(state.loads.reaction, axis=0)}
    if rec.crack is not None:
        record["crack"] = rec.crack
    return new, wall, felt, record


def step(S: Structure, volume_f, params: Params, state: State, dt, solid=None, iface=None, prebuilt=None):
    """One time step; returns ``(state, record)``. Coupled (``S.n_virtual``): the fluid's
    loads from the last rates drive the NMM step (``solid``, ``iface``, the solid's
    ``prebuilt`` Newmark system), the virtual particles follow it, then the fluid advances
    against the moved boundary (paper section 4)."""
    f = state.fluid
    wall, solid_state, felt, solid_record = state.wall, state.solid, state.felt, {}
    if S.n_virtual:
        solid_state, wall, felt, solid_record = _solid_step(S, params.solid, solid, iface, state, dt,
                                                            prebuilt)
        params = _driven(solid, params, state.t + dt)

    def rates(aux, x, v, rho):
        nbr, loads, _ = aux
        nbr, out, new_loads = _rates(S, params, volume_f, wall, f.active, nbr, x, v, rho)
        return (nbr, loads if new_loads is None else new_loads, out.crossing), out.dv, out.drho

    (nbr, loads, crossing), x, v, rho, dv, drho = S.integrator.advance(
        rates, (state.neighbors, state.loads, None), f.x, f.v, f.rho, f.dv_dt, f.drho_dt, dt
    )
    if S.n_wall:
        x, v, loads = _keep_out(S, volume_f, params, x, v, wall, nbr, loads, dt,
                                crossing if S.integrator.rates_at_new_positions else None)
    if S.n_virtual and S.load_relaxation != 1.0:
        w = S.load_relaxation
        loads = jax.tree.map(lambda new, old: w * new + (1.0 - w) * old, loads, state.loads)
    if S.shepard_every:
        def regularise(rho):
            P = _particles(S, params, x, v, rho, f.active, volume_f, wall, nbr.idx[S.n_fluid:])
            return fluid.shepard_density(S.kernel, S.h, P, nbr.idx[:S.n_fluid])

        with jax.named_scope("shepard"):
            due = (state.step + 1) % S.shepard_every == 0
            rho = jax.lax.cond(due, regularise, lambda r: r, rho)
    f_new, status = _guard(S, params, f, FluidState(x, v, rho, f.active, dv, drho),
                           state.status, state.step + 1)
    status = status._replace(overflow_step=_first(status.overflow_step, nbr.error != 0, state.step + 1))
    if S.n_virtual:  # a solid that blew up (non-finite, or flung far out of the domain) stops the run
        lo, hi = jnp.asarray(S.lower), jnp.asarray(S.upper)
        far = jnp.any((wall.x[-S.n_virtual:] < 2 * lo - hi) | (wall.x[-S.n_virtual:] > 2 * hi - lo))
        bits = (jnp.where(~jnp.all(jnp.isfinite(solid_state.solid.u)), SOLID_NONFINITE, 0)
                | jnp.where(far, SOLID_RUNAWAY, 0))
        status = status._replace(nonfinite=status.nonfinite | bits,
                                 nonfinite_step=_first(status.nonfinite_step, bits > 0, state.step + 1))
    new = State(f_new, wall, nbr, status, state.step + 1, state.t + dt, solid_state, loads, felt)
    record = _observe(S, params, f_new)
    record.update(solid_record)
    record["t"] = new.t
    return new, record


def _keep_out(S: Structure, volume_f, params, x, v, wall, nbr, loads, dt, crossing):
    """No fluid particle inside a wall or the solid (:func:`walls.keep_out`, margin 1e-3
    dx); ``crossing``: the last rates' (s, row) when they were evaluated at x (None: found
    here); with reaction loads, the solid's rows take the momentum of the push."""
    if crossing is None:
        crossing = walls.crossing(x, wall, nbr.idx[:S.n_fluid], S.n_fluid, S.dx)
    s, row = crossing
    x, v, dv = walls.keep_out(x, v, wall, s, row, 1e-3 * S.dx)
    if S.n_virtual and S.load_model == "reaction":
        impulse = (params.rho0 * volume_f)[:, None] * dv / dt
        first = S.n_wall - S.n_virtual
        rows = jnp.where(row >= first, row - first, S.n_virtual)  # rigid rows: dropped
        reaction = loads.reaction.at[rows].add(-impulse, mode="drop")
        loads = loads._replace(reaction=reaction)
    return x, v, loads


def _solid_args(scene: Scene, params, dt):
    """(solid, interface with its added mass, prebuilt Newmark system) of a coupled scene;
    Nones otherwise."""
    if not scene.structure.n_virtual:
        return None, None, None

    def args(scene, params, dt):
        iface = coupled_interface(scene, params)
        if scene.solid.fracture is not None:  # a cracking solid carries its own (nmm_run.step)
            return iface, None
        return iface, nmm_run.prebuilt_system(scene.solid, params.solid, dt, iface.added_mass,
                                              iface.impedance)

    iface, prebuilt = jax.jit(args)(scene, params, dt)  # compiled, not op by op
    return scene.solid, iface, prebuilt


def rollout(scene: Scene | SolidScene, params: Params | None, n_steps: int, state: State | None = None,
            *, dt=None, chunk: int | None = None, record_every: int = 1, checkpoint: bool = True):
    """Pure, differentiable run of ``n_steps`` steps: ``(final_state, records)``.

    ``params``: the scene's tree (None: its defaults), checked against it (structure on
    the host; ranges on concrete values, or guarded by ``eqx.error_if`` when traced).
    ``records`` holds each observer's value (and a coupled solid's probes, loads and
    energies) every ``record_every`` steps, stacked on axis 0, and ``t``. Reverse mode
    keeps one state per checkpointed ``chunk`` of steps (:func:`jaxfsi.scan.checkpointed_scan`;
    ``checkpoint=False``: every step's). Usable under ``jax.jit``, ``jax.grad``,
    ``jax.jvp`` and ``jax.vmap`` over params (with ``scene`` closed over); no host checks
    happen here: read ``state.status`` and ``state.neighbors.error``. A
    :class:`SolidScene` runs :func:`jaxfsi.nmm.run.rollout`.
    """
    if isinstance(scene, SolidScene):
        return nmm_run.rollout(scene, params, n_steps, state, chunk=chunk, record_every=record_every,
                               checkpoint=checkpoint)
    params = params_mod.checked(scene.params, params)
    S = scene.structure
    dt = jnp.asarray(scene.dt if dt is None else dt, scene.fluid_x.dtype)
    solid, iface, prebuilt = _solid_args(scene, params, dt)
    state = initial_state(scene, params, iface) if state is None else state
    return checkpointed_scan(
        lambda s: step(S, scene.fluid_volume, params, s, dt, solid, iface, prebuilt), state, n_steps,
        chunk=chunk, record_every=record_every, checkpoint=checkpoint)


@functools.lru_cache(maxsize=32)
def _chunk_fn(S: Structure, n: int):
    def run(volume_f, params, state, dt, solid, iface, prebuilt):
        return jax.lax.scan(lambda s, _: step(S, volume_f, params, s, dt, solid, iface, prebuilt), state,
                            None, length=n)

    return jax.jit(run)


_EXECUTABLES = {}


def compiled_chunk(S: Structure, n: int, volume_f, params, state, dt, solid=None, iface=None,
                   prebuilt=None):
    """The compiled chunk of ``n`` steps for this structure and these argument shapes,
    compiled once and reused (new parameter values never recompile). Returns
    ``(executable, compile_s)`` with compile_s = 0 when it was already compiled."""
    args = (volume_f, params, state, dt, solid, iface, prebuilt)
    key = (S, n, jax.tree.structure(args),
           tuple((a.shape, a.dtype) for a in jax.tree.leaves(args)))
    if key in _EXECUTABLES:
        return _EXECUTABLES[key], 0.0
    t0 = time.perf_counter()
    executable = _chunk_fn(S, n).lower(*args).compile()
    _EXECUTABLES[key] = executable
    return executable, time.perf_counter() - t0


class Result(NamedTuple):
    """What :func:`simulate` returns: the JSON-ready ``summary``, the ``final`` state,
    ``frames`` (a list of ``(t, x, p, active)`` numpy snapshots of the fluid),
    ``records`` (numpy arrays of every observer, every step) and, in a coupled scene,
    ``solid_frames`` (a list of ``(t, u, boundary)`` snapshots of the solid's patch DOFs
    and boundary particles, taken with ``frames``); where cracks grow, ``crack_frames``
    (``(t, u, topology, cracks)`` on the host, taken with the solid's frames)."""

    summary: dict
    final: State
    frames: list
    records: dict
    solid_frames: list = []
    crack_frames: list = []


def check_state(scene: Scene, state: State) -> None:
    """Raise on the host if the run blew up or a neighbour capacity overflowed."""
    status = state.status
    bits = int(status.nonfinite)
    if bits:
        fields = [name for k, name in enumerate(NONFINITE_FIELDS) if bits >> k & 1]
        what = [f"non-finite {' and '.join(fields)} of a fluid particle"] if fields else []
        if bits & SOLID_NONFINITE:
            what.append("non-finite displacement of the solid")
        if bits & SOLID_RUNAWAY:
            what.append("a runaway solid (a boundary particle farther outside the domain than its size)")
        if bits & FLUID_LOST:
            excluded = dict(zip(EXCLUSION_CAUSES, np.asarray(status.excluded).tolist()))
            what.append(f"more than {scene.structure.max_excluded_fraction:.0%} of the fluid excluded "
                        f"({sum(excluded.values())} of {scene.structure.n_fluid} by step {int(state.step)}: "
                        f"{excluded})")
        step = int(status.nonfinite_step)
        raise SimulationError(f"{' and '.join(what)} at step {step} (t = {step * scene.dt:.6g} s) in scene "
                              f"{scene.name!r}")
    try:
        neighbors.check(scene.structure.spec, state.neighbors)
    except neighbors.CapacityError as err:
        step = int(status.overflow_step) if int(status.overflow_step) >= 0 else int(state.step)
        raise neighbors.CapacityError(f"scene {scene.name!r} at step {step}: {err}") from None


def _progress(done, total, t, rate):
    bar = "#" * int(30 * done / total)
    sys.stderr.write(f"\r[{bar:<30}] {100 * done / total:5.1f}%  step {done}/{total}  "
                     f"t = {t:.4f} s  {rate:.3g} particle-steps/s")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def simulate(scene: Scene, *, t_end: float | None = None, n_steps: int | None = None,
             params: Params | None = None, progress: bool | None = None) -> Result:
    """Run ``scene`` to ``t_end`` [s] (default the scene's) or for ``n_steps`` steps.

    Compiles one chunk of ``scene.save_every`` steps once and calls it until done
    (rounding the step count up to whole chunks), checking after every chunk for blow-up
    (:class:`SimulationError`) and capacity overflow (``neighbors.CapacityError``).
    Exclusions above 1 % of the fluid give a warning. A :class:`SolidScene` runs through
    :func:`jaxfsi.nmm.run.simulate`.
    """
    if isinstance(scene, SolidScene):
        return nmm_run.simulate(scene, t_end=t_end, n_steps=n_steps, params=params, progress=progress)
    S = scene.structure
    params = params_mod.checked(scene.params, params)
    if n_steps is None:
        t_end = scene.t_end if t_end is None else t_end
        if not t_end > 0:
            raise ValueError(f"t_end must be positive, got {t_end}")
        n_steps = int(math.ceil(t_end / scene.dt - 1e-9))
    elif n_steps < 1:
        raise ValueError(f"n_steps must be positive, got {n_steps}")
    chunk = min(scene.save_every, n_steps)
    n_chunks = int(math.ceil(n_steps / chunk))
    n_steps = n_chunks * chunk
    progress = sys.stderr.isatty() if progress is None else progress

    dt = jnp.asarray(scene.dt, scene.fluid_x.dtype)
    solid_args = _solid_args(scene, params, dt)  # the solid's Newmark system, built once a run
    state = jax.jit(initial_state)(scene, params, solid_args[1])  # compiled once, not op by op
    compiled, compile_s = compiled_chunk(S, chunk, scene.fluid_volume, params, state, dt, *solid_args)

    frames = [_frame(params, state)]
    solid_frames = [_solid_frame(S, state)] if S.n_virtual else []
    cracking = S.n_virtual and state.solid.fracture is not None
    crack_frames = [nmm_run.crack_frame(state.solid)] if cracking else []
    records = []
    t0 = time.perf_counter()
    with compiles.counting() as recompiles:
        for k in range(n_chunks):
            state, rec = compiled(scene.fluid_volume, params, state, dt, *solid_args)
            check_state(scene, state)
            records.append(jax.device_get(rec))
            frames.append(_frame(params, state))
            if S.n_virtual:
                solid_frames.append(_solid_frame(S, state))
            if cracking:
                crack_frames.append(nmm_run.crack_frame(state.solid))
            if progress:
                el = time.perf_counter() - t0
                _progress((k + 1) * chunk, n_steps, float(state.t), S.n_fluid * (k + 1) * chunk / el)
    run_s = time.perf_counter() - t0
    records = jax.tree.map(lambda *r: np.concatenate(r), *records)

    excluded = np.asarray(state.status.excluded)
    if excluded.sum() > 0.01 * S.n_fluid:
        warnings.warn(f"{int(excluded.sum())} of {S.n_fluid} fluid particles were excluded "
                      f"({dict(zip(EXCLUSION_CAUSES, excluded.tolist()))})", stacklevel=2)
    summary = {
        "scene": scene.name,
        "precision": "float64" if scene.fluid_x.dtype == jnp.float64 else "float32",
        "n_fluid": S.n_fluid,
        "n_virtual": S.n_wall,
        "n_patches": 0,
        "n_elements": 0,
        "n_steps": n_steps,
        "dt_s": scene.dt,
        "dt_bound_s": scene.dt_bound,
        "t_end_s": float(state.t),
        "compile_s": compile_s,
        "run_s": run_s,
        "particle_steps_per_s": S.n_fluid * n_steps / run_s,
        "finite": True,
        "excluded": dict(zip(EXCLUSION_CAUSES, excluded.tolist())),
        "neighbor_builds": int(state.neighbors.n_builds),
        "capacities": {"cell_capacity": S.spec.cell_capacity, "max_neighbors": S.spec.max_neighbors,
                       "max_cell_seen": int(state.neighbors.max_cell),
                       "max_neighbors_seen": int(state.neighbors.max_count)},
        "metrics": {},
        "series": {},
    }
    if S.n_virtual:
        _coupled_summary(scene, records, summary)
        summary["metrics"]["solid_intrusions"] = solid_intrusions(scene, frames, solid_frames)
        if cracking:
            nmm_run.crack_summary(scene.solid, records.pop("crack"), state.solid, summary, records,
                                  recompiles[0])
    if scene.metrics is not None:
        metrics, series = scene.metrics(scene, records, state, frames)
        summary["metrics"].update(metrics)
        summary["series"].update(series)
    return Result(summary, state, frames, records, solid_frames, crack_frames)


def _coupled_summary(scene: Scene, records, summary):
    """The solid's size, its CG report and the momentum balance across the interface:
    mean |sum of the loads on the solid - sum of the reactions of the fluid's pair forces|
    over the mean |sum of the reactions| (0 to round-off for the "reaction" model)."""
    solid = scene.solid
    converged, cg_metrics = nmm_run.cg_report(records["cg_converged"], records["cg_residual"],
                                              records["cg_iterations"])
    gap = np.linalg.norm(records["interface_load"] - records["interface_reaction"], axis=1)
    size = np.linalg.norm(records["interface_reaction"], axis=1)
    summary.update({
        "n_patches": solid.cover.n_patches, "n_elements": solid.cover.n_elements,
        "n_dof": solid.cover.n_patches * solid.structure.model.dofs_per_patch,
        "load_model": scene.structure.load_model, "cg_converged": converged,
    })
    summary["metrics"].update(cg_metrics)
    summary["metrics"]["interface_force_imbalance_rel"] = float(np.mean(gap) / max(np.mean(size), 1e-300))
    summary["metrics"].update(energy_balance(records))


def solid_intrusions(scene: Scene, frames, solid_frames):
    """The most active fluid particles found inside the solid in any saved frame: on the
    solid's side of the nearest foot of a boundary particle on the deformed wetted
    boundary (within a kernel support of it; crack-face particles where they are open)
    and under that foot's piece of the face (within 0.6 spacings of it along the face:
    feet stand at most a spacing apart, so a point under a face is within half a spacing
    of one; a point past the end of a wetted polyline, over an unwetted edge, is not
    under it), unless the particle stands in front of another face, over one of its feet
    (within a spacing of it along the face): beside a corner of the body, in an open
    crack, the nearest foot may be on the next face."""
    support, spacing = scene.structure.kernel.support * scene.structure.h, scene.structure.dx
    worst = 0
    for (_, x, _, active), (_, _, (wall_x, normal, depth, size)) in zip(frames, solid_frames):
        acting = size > 0
        foot, normal = (wall_x + depth[:, None] * normal)[acting], normal[acting]
        x = x[active]
        for rows in np.array_split(np.arange(len(x)), max(len(x) // 512, 1)):
            d = x[rows, None, :] - foot[None]
            dist = np.sum(d * d, axis=2)
            height = np.sum(d * normal[None], axis=2)  # in front of each foot's face (> 0)
            near = np.argmin(dist, axis=1)
            at = np.arange(len(rows))
            h = height[at, near]
            under = dist[at, near] - h**2 <= (0.6 * spacing) ** 2
            behind = (dist[at, near] < support**2) & (h < -1e-9 * support) & under
            over_a_face = np.any((height >= 0) & (height < support) & (dist - height**2 < spacing**2), axis=1)
            worst = max(worst, int(np.sum(behind & ~over_a_face))) if len(rows) else worst
    return worst


def energy_balance(records):
    """The solid's energy against the work the fluid did on it: the gain E(t) - E(0) of
    its energy with the fluid layer it carries (:func:`jaxfsi.nmm.run.carried_energy`)
    [J/m], the work W(t) of the load each step solved with (the fluid's plus the
    added-mass term; the two ends of a step weighted (1 - gamma, gamma)), and the largest
    excess max_t (E - E(0) - W) over the largest |W| (<= 0: the solid does not create
    energy; a discrete balance, so to the step's truncation, not to round-off)."""
    gain = np.cumsum(records["solid_energy_change"])
    work = np.cumsum(records["interface_work"])
    scale = max(float(np.max(np.abs(work))), 1e-300)
    return {"solid_energy_gain_max_j": float(np.max(gain)), "interface_work_j": float(work[-1]),
            "solid_energy_excess_over_work_rel": float(np.max(gain - work)) / scale}


def _frame(params, state: State):
    f = state.fluid
    p = eos.pressure(f.rho, params.rho0, params.c0)
    return (float(state.t), np.asarray(f.x), np.asarray(p), np.asarray(f.active))


def _solid_frame(S: Structure, state: State):
    """(t, u, boundary): the solid's patch DOFs and its boundary particles (x, normal,
    depth, size of the virtual rows) as the step left them."""
    rows = _virtual_rows(S, state.wall)
    boundary = tuple(np.asarray(a) for a in (rows.x, rows.normal, rows.depth, rows.size))
    return float(state.t), np.asarray(state.solid.solid.u), boundary
