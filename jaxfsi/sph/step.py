"""The fluid's stepper: WCSPH particles advanced one step against boundary particles.

The fluid part of a scene is a :class:`Fluid` (its static :class:`FluidStructure` and the
particles at t = 0); :func:`initial_state` evaluates its rates once; :func:`step` advances
the particles by the structure's integrator against the boundary rows it is given
(rigid walls, then a coupled solid's virtual particles, where the solid put them), keeps
them out of the walls, regularises the density and applies the guards.
"""

import dataclasses
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float, Int, ScalarLike

from ..errors import FLUID_FIELDS, Failure, Status, first
from . import eos, fluid, neighbors, walls
from .integrators import AbstractIntegrator
from .kernels import AbstractKernel
from .observers import AbstractObserver
from .walls import AbstractWallModel, WallState


@dataclasses.dataclass(frozen=True)
class FluidStructure:
    """Everything about the fluid that is fixed at trace time (hashable: the jit key).
    ``n_wall`` boundary rows follow the ``n_fluid`` particles; with ``reactions`` the pair
    forces' reactions on them are summed (a coupled solid's loads)."""

    kernel: AbstractKernel
    integrator: AbstractIntegrator
    walls: AbstractWallModel | None
    spec: neighbors.NeighborSpec
    dx: float
    h: float
    lower: tuple[float, float]
    upper: tuple[float, float]
    n_fluid: int
    n_wall: int
    shepard_every: int
    delta_sph: bool
    observers: tuple[tuple[str, AbstractObserver], ...]
    density_bounds: tuple[float, float] = (0.7, 1.3)
    max_cells_per_step: float = 0.9
    reactions: bool = False
    #: Monaghan's artificial viscosity traced (alpha), or left out of the step
    artificial_viscosity: bool = True
    #: the laminar viscosity traced (nu), or left out of the step
    laminar_viscosity: bool = True
    #: a run that has excluded more than this fraction of its fluid stops (a blow-up)
    max_excluded_fraction: float = 0.1


class Fluid(eqx.Module):
    """The fluid part of a scene: x (nf, 2) [m], v (nf, 2) [m/s], p (nf,) [Pa] the initial
    pressure (the density follows from it by eq. 7), volume (nf,) [m^2] (mass = rho0
    volume); ``wall``: the boundary particles at t = 0 (rigid walls, then a coupled
    solid's virtual particles), or None."""

    structure: FluidStructure = eqx.field(static=True)
    x: Float[Array, "n_fluid 2"]
    v: Float[Array, "n_fluid 2"]
    p: Float[Array, " n_fluid"]
    volume: Float[Array, " n_fluid"]
    wall: WallState | None


class FluidState(NamedTuple):
    """Fluid particles: x (nf, 2) [m], v (nf, 2) [m/s], rho (nf,) [kg/m^3], active (nf,)
    bool, the rates last evaluated, dv_dt [m/s^2] and drho_dt [kg/m^3/s], and the
    neighbour list of every row."""

    x: Float[Array, "n_fluid 2"]
    v: Float[Array, "n_fluid 2"]
    rho: Float[Array, " n_fluid"]
    active: Bool[Array, " n_fluid"]
    dv_dt: Float[Array, "n_fluid 2"]
    drho_dt: Float[Array, " n_fluid"]
    neighbors: neighbors.NeighborList


class Boundary(NamedTuple):
    """What a step left on the boundary rows: their pressure (n_wall,) [Pa] and the
    reaction (n_wall, 2) [N/m] of the pair forces on them (None without ``reactions``) at
    the last rate evaluation; the keep-out's velocity change (nf, 2) [m/s] of each fluid
    particle and the row that pushed it (None before a step)."""

    pressure: Float[Array, " n_wall"]
    reaction: Float[Array, "n_wall 2"] | None
    pushed: Float[Array, "n_fluid 2"] | None = None
    row: Int[Array, " n_fluid"] | None = None


def _all_positions(S: FluidStructure, x_f, wall):
    return x_f if S.n_wall == 0 else jnp.concatenate([x_f, wall.x])


def _all_active(S: FluidStructure, active_f, wall):
    """The active rows: the fluid's, and the boundary particles that stand for something
    (a crack face's are of no size until it opens: :mod:`jaxfsi.coupling`)."""
    return active_f if S.n_wall == 0 else jnp.concatenate([active_f, wall.size > 0])


def particles(S: FluidStructure, params, x_f, v_f, rho_f, active_f, volume_f, wall, idx_wall):
    """All rows (fluid, then the rows of ``wall`` with the wall model's pressure and density
    from their fluid neighbours ``idx_wall``; the fluid's alone where ``wall`` is None)."""
    p_f = eos.pressure(rho_f, params.rho0, params.c0)
    m_f = params.rho0 * volume_f
    zero = jnp.zeros_like(p_f)
    if wall is None:
        return fluid.Particles(x_f, v_f, rho_f, p_f, m_f, active_f, 0.0 * x_f, zero, zero, zero)
    p_w = S.walls.pressure(S.kernel, S.h, params, wall, x_f, p_f, rho_f, active_f, idx_wall,
                           acceleration=wall.a)
    rho_w = S.walls.density(params, p_w)
    cat = jnp.concatenate
    if S.walls.surface:
        m_w, length = jnp.zeros_like(p_w), cat([zero, wall.size])
    else:
        m_w, length = rho_w * wall.size, jnp.zeros(S.n_fluid + wall.x.shape[0], p_f.dtype)
    return fluid.Particles(
        cat([x_f, wall.x]), cat([v_f, wall.v]), cat([rho_f, rho_w]), cat([p_f, p_w]),
        cat([m_f, m_w]), _all_active(S, active_f, wall), cat([0.0 * x_f, wall.normal]),
        length, cat([zero, wall.depth]), cat([zero, wall.reach]),
    )


def wet_rows(S: FluidStructure, nbr: neighbors.NeighborList, wall: WallState):
    """What the pair passes evaluate: the fluid rows' neighbours (nf, K), and of the wall
    only its rows that list a fluid neighbour (``nbr.wet``; a dry row adds nothing), their
    :class:`WallState` and neighbours (wet_capacity, K); the padding index of both the
    number of rows they make, nf + wet_capacity (a padding wet row: no size, inactive)."""
    nf, n = S.n_fluid, S.n_fluid + S.spec.wet_capacity
    idx_f = nbr.idx[:nf]
    idx_w = fluid.pad(nbr.idx[nf:], n)[nbr.wet]
    wet = jax.tree.map(lambda a: fluid.pad(a, 0)[nbr.wet], wall)
    return jnp.where(idx_f < nf, idx_f, n), jnp.where(idx_w < nf, idx_w, n), wet


def _to_all_rows(S: FluidStructure, nbr, values):
    """Per wet wall row ``values`` (wet_capacity, ...) as per wall row (n_wall, ...), 0 on
    the dry rows."""
    return jnp.zeros((S.n_wall,) + values.shape[1:], values.dtype).at[nbr.wet].set(values, mode="drop")


def _rates(S: FluidStructure, params, volume_f, wall, active_f, nbr, x_f, v_f, rho_f):
    """Refresh the neighbour list at x_f, then the fluid rates (eqs. 5-6): ``(nbr, rates,
    boundary)``, the :class:`fluid.Rates` (their crossings at x_f included where there are
    walls, by wall row) and the :class:`Boundary` rows' pressure and reactions (None
    without walls)."""
    nbr = neighbors.update(S.spec, nbr, _all_positions(S, x_f, wall), _all_active(S, active_f, wall),
                           S.n_fluid)
    idx_f, idx_w, wet = (nbr.idx, None, None) if not S.n_wall else wet_rows(S, nbr, wall)
    P = particles(S, params, x_f, v_f, rho_f, active_f, volume_f, wet, idx_w)
    out = fluid.rates(S.kernel, S.h, params, P, idx_f, idx_w, delta_sph=S.delta_sph,
                      artificial_viscosity=S.artificial_viscosity, laminar_viscosity=S.laminar_viscosity,
                      surface_walls=S.n_wall > 0 and S.walls.surface,
                      spacing=S.dx if S.n_wall else None, reactions=S.reactions)
    if not S.n_wall:
        return nbr, out, None
    s, row = out.crossing
    out = out._replace(crossing=(s, fluid.pad(nbr.wet, S.n_wall)[row]))
    reaction = None if out.reaction is None else _to_all_rows(S, nbr, out.reaction)
    return nbr, out, Boundary(_to_all_rows(S, nbr, P.p[S.n_fluid:]), reaction)


def initial_state(part: Fluid, params, wall: WallState | None) -> tuple[FluidState, Boundary | None]:
    """The fluid at t = 0 (density from the initial pressure, eq. 7), its neighbour list
    and its rates against ``wall``: ``(state, boundary)``."""
    S = part.structure
    rho = eos.density(part.p, params.rho0, params.c0)
    active = jnp.ones(S.n_fluid, bool)
    nbr = neighbors.build(S.spec, _all_positions(S, part.x, wall), _all_active(S, active, wall), S.n_fluid)
    nbr, out, boundary = _rates(S, params, part.volume, wall, active, nbr, part.x, part.v, rho)
    return FluidState(part.x, part.v, rho, active, out.dv, out.drho, nbr), boundary


def initial_status(state: FluidState | None) -> Status:
    """No particle excluded, nothing non-finite; the neighbour list's overflow at t = 0."""
    overflow = jnp.int32(-1)
    if state is not None:
        overflow = jnp.where(state.neighbors.error != 0, 0, -1).astype(jnp.int32)
    return Status(jnp.zeros(3, jnp.int32), jnp.int32(0), jnp.int32(-1), overflow)


def guard(S: FluidStructure, params, f_old: FluidState, f_new: FluidState, status: Status, n):
    """Exclude particles that left the domain, whose density left its bounds or that moved
    more than ``max_cells_per_step`` cells (DualSPHysics' rules); flag non-finite values
    and a fluid lost (more than ``max_excluded_fraction`` excluded) at step ``n``."""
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
    nonfinite = sum(member.where(b) for member, b in zip(FLUID_FIELDS, bits))
    excluded = status.excluded + jnp.sum(causes, axis=1).astype(jnp.int32)
    lost = jnp.sum(excluded) > S.max_excluded_fraction * S.n_fluid  # a flow that blew up or left
    nonfinite = nonfinite | Failure.FLUID_LOST.where(lost)
    status = status._replace(excluded=excluded, nonfinite=status.nonfinite | nonfinite,
                             nonfinite_step=first(status.nonfinite_step, nonfinite > 0, n))
    return f_new._replace(x=x, v=v, rho=rho, active=active), status


def _keep_out(S: FluidStructure, x, v, wall, nbr, crossing):
    """No fluid particle inside a wall or the solid (:func:`walls.keep_out`, margin 1e-3
    dx); ``crossing``: the last rates' (s, row) when they were evaluated at x (None: found
    here). Returns x, v, the velocity change and the row that pushed each particle."""
    if crossing is None:
        crossing = walls.crossing(x, wall, nbr.idx[S.n_fluid:], S.n_fluid, S.dx)
    s, row = crossing
    x, v, dv = walls.keep_out(x, v, wall, s, row, 1e-3 * S.dx)
    return x, v, dv, row


def step(part: Fluid, params, state: FluidState, status: Status, wall: WallState | None, dt: ScalarLike,
         n: Int[ArrayLike, ""]) -> tuple[FluidState, Status, Boundary | None]:
    """One step of the fluid to step number ``n`` against the boundary rows ``wall``;
    returns ``(state, status, boundary)`` (boundary: :class:`Boundary`, None without walls)."""
    S, volume = part.structure, part.volume

    def rates(aux, x, v, rho):
        nbr, boundary, _ = aux
        nbr, out, new = _rates(S, params, volume, wall, state.active, nbr, x, v, rho)
        return (nbr, boundary if new is None else new, out.crossing), out.dv, out.drho

    (nbr, boundary, crossing), x, v, rho, dv, drho = S.integrator.advance(
        rates, (state.neighbors, None, None), state.x, state.v, state.rho, state.dv_dt, state.drho_dt, dt
    )
    if S.n_wall:
        found = crossing if S.integrator.rates_at_new_positions else None
        x, v, pushed, row = _keep_out(S, x, v, wall, nbr, found)
        boundary = boundary._replace(pushed=pushed, row=row)
    if S.shepard_every:
        def regularise(rho):
            P = particles(S, params, x, v, rho, state.active, volume, None, None)  # the fluid's alone
            return fluid.shepard_density(S.kernel, S.h, P, jnp.minimum(nbr.idx[:S.n_fluid], S.n_fluid))

        with jax.named_scope("shepard"):
            due = n % S.shepard_every == 0
            rho = jax.lax.cond(due, regularise, lambda r: r, rho)
    new, status = guard(S, params, state, FluidState(x, v, rho, state.active, dv, drho, nbr), status, n)
    status = status._replace(overflow_step=first(status.overflow_step, nbr.error != 0, n))
    return new, status, boundary


def observe(part: Fluid, params, state: FluidState) -> dict[str, Array]:
    """Each of the structure's observers at ``state``, by name."""
    S = part.structure
    p = eos.pressure(state.rho, params.rho0, params.c0)
    return {name: obs(S.kernel, S.h, params, state.x, state.v, state.rho, p, state.active)
            for name, obs in S.observers}
