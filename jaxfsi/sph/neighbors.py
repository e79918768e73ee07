"""Fixed-capacity neighbour search: a uniform-grid cell list built by sorting, inside jit.

The list is a Verlet list: it holds every pair closer than ``r_cut + skin`` when it is
built, and is rebuilt only once some particle has moved more than ``skin / 2`` since, so
every pair closer than ``r_cut`` is always in it. Capacities (particles per cell,
neighbours per particle) are fixed on the host by :func:`allocate` from the initial
state; an overflow is never a silently dropped pair: it sets an error bit and the
largest count seen, which :func:`check` turns into a message naming the capacity and
the value to use.
"""

import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..errors import CapacityError

CELL_OVERFLOW = 1
NEIGHBOR_OVERFLOW = 2
WET_OVERFLOW = 4

_OFFSETS = np.array([(i, j) for j in (-1, 0, 1) for i in (-1, 0, 1)], dtype=np.int32)
#: a fluid row's cells: its own column and the next (the columns to its left hold no
#: neighbour after it)
_AHEAD = _OFFSETS[_OFFSETS[:, 0] >= 0]


class NeighborSpec(eqx.Module):
    """Static structure of the search: grid, capacities, radii (part of the jit key)."""

    lower: tuple[float, float] = eqx.field(static=True)
    cell_size: float = eqx.field(static=True)
    n_cells: tuple[int, int] = eqx.field(static=True)
    r_cut: float = eqx.field(static=True)
    skin: float = eqx.field(static=True)
    cell_capacity: int = eqx.field(static=True)
    max_neighbors: int = eqx.field(static=True)
    #: the wall rows the pair passes evaluate: those with a listed fluid neighbour
    wet_capacity: int = eqx.field(static=True, default=0)

    def __check_init__(self):
        if self.cell_size < self.r_cut + self.skin - 1e-12:
            raise ValueError("cell_size must be at least r_cut + skin")
        if self.cell_capacity < 1 or self.max_neighbors < 1 or self.wet_capacity < 0:
            raise ValueError("cell_capacity and max_neighbors must be positive, wet_capacity non-negative")


class NeighborList(NamedTuple):
    """Padded neighbour indices: row i lists fluid particles j with |x_i - x_j| < r_cut + skin
    (a fluid row those after it, a wall row all: :func:`build`).

    ``idx`` (n, max_neighbors) int32 with the padding value n; ``wet`` (wet_capacity,)
    int32 the wall rows (counted from the first wall row) that list a fluid neighbour, in
    order, padded with n_wall: the only wall rows the pair passes need; ``x_ref`` (n, 2)
    [m] the positions at the last build; ``error`` bit flags; ``max_cell``,
    ``max_count`` and ``max_wet`` the largest cell occupancy, neighbour count and number
    of wet wall rows seen; ``n_builds`` builds so far; ``active_ref`` (n,) the particles
    active at the last build.
    """

    idx: jax.Array
    wet: jax.Array
    x_ref: jax.Array
    error: jax.Array
    max_cell: jax.Array
    max_count: jax.Array
    max_wet: jax.Array
    n_builds: jax.Array
    active_ref: jax.Array


def _cell_coords(spec, x):
    return jnp.floor((x - jnp.asarray(spec.lower, x.dtype)) / spec.cell_size).astype(jnp.int32)


def _running_count(keep):
    """The inclusive running count of ``keep`` (n, cells, cap) along each row, cell by cell
    and slot by slot: a chain of adds over the slots and a cumulative sum over the cells
    (on the CPU several times faster than one cumulative sum along the whole row)."""
    k = keep.astype(jnp.int32)
    within = [k[..., 0]]
    for s in range(1, k.shape[-1]):
        within.append(within[-1] + k[..., s])
    within = jnp.stack(within, axis=-1)
    total = within[..., -1]
    return within + (jnp.cumsum(total, axis=1) - total)[..., None]


def _rows(spec: NeighborSpec, x, ic, inside, order, start, count, rows, n_fluid, ahead):
    """The listed neighbours of ``rows`` (a slice of the particles): ``(idx (rows,
    max_neighbors), counts (rows,))``; with ``ahead`` (fluid rows) only the fluid after the
    row's particle, from the cells of :data:`_AHEAD`, else all the fluid of the 9 cells."""
    offsets = _AHEAD if ahead else _OFFSETS
    n = x.shape[0]
    nx, ny = spec.n_cells
    cap, k_max = spec.cell_capacity, spec.max_neighbors
    ic_r, xr = ic[rows], x[rows]
    nc = ic_r[:, None, :] + offsets[None]
    valid_cell = inside[rows, None] & jnp.all((nc >= 0) & (nc < jnp.array([nx, ny])), axis=2)
    ncid = jnp.where(valid_cell, nc[..., 0] + nx * nc[..., 1], 0)
    c_count = jnp.where(valid_cell, count[ncid], 0)
    slot = jnp.arange(cap, dtype=jnp.int32)
    j = order[jnp.clip(start[ncid][..., None] + slot, 0, n - 1)]
    j = jnp.where(slot < c_count[..., None], j, n)  # (rows, cells, cap)

    # By components: on the CPU a trailing axis of length 2 does not vectorise.
    x_pad, y_pad = jnp.append(x[:, 0], jnp.inf), jnp.append(x[:, 1], jnp.inf)
    xj = x_pad[j]
    d2 = (xr[:, 0, None, None] - xj) ** 2 + (xr[:, 1, None, None] - y_pad[j]) ** 2
    r_list = spec.r_cut + spec.skin
    me = jnp.arange(n, dtype=jnp.int32)[rows][:, None, None]
    keep = (j < n_fluid) & (d2 < r_list**2) & (j != me)
    if ahead:  # each fluid pair once: in the row of the end with the smaller x (then index)
        keep &= (xj > xr[:, 0, None, None]) | ((xj == xr[:, 0, None, None]) & (j > me))
    pos = _running_count(keep) - 1
    target = jnp.where(keep & (pos < k_max), pos, k_max)
    local = jnp.arange(j.shape[0], dtype=jnp.int32)[:, None, None]
    idx = jnp.full((j.shape[0], k_max + 1), n, jnp.int32).at[local, target].set(jnp.where(keep, j, n))
    return idx[:, :k_max], pos[:, -1, -1] + 1


@jax.named_scope("neighbors")
def build(spec: NeighborSpec, x, active, n_fluid: int, previous: NeighborList | None = None):
    """Build the list from positions ``x`` (n, 2) [m], the first ``n_fluid`` (static) fluid.

    Rows list ``active`` fluid neighbours, each pair once: a wall row all the fluid near
    it, a fluid row the fluid neighbours after it (larger x, then index), so a fluid-fluid
    pair is in the row of one end and a fluid-wall pair in the wall's row (wall-wall pairs
    are never needed). Inactive particles and particles outside the grid take part in no
    pair. The wall rows that list a fluid neighbour, the only ones the pair passes need,
    are listed in ``wet`` (at most ``spec.wet_capacity``).
    """
    x = jax.lax.stop_gradient(x)
    n = x.shape[0]
    nx, ny = spec.n_cells
    n_cells = nx * ny

    ic = _cell_coords(spec, x)
    inside = active & jnp.all((ic >= 0) & (ic < jnp.array([nx, ny])), axis=1)
    cid = jnp.where(inside, ic[:, 0] + nx * ic[:, 1], n_cells)
    order = jnp.argsort(cid, stable=True).astype(jnp.int32)
    start = jnp.searchsorted(cid[order], jnp.arange(n_cells + 1), side="left").astype(jnp.int32)
    count = start[1:] - start[:-1]

    grid = (spec, x, ic, inside, order, start, count)
    parts = [_rows(*grid, slice(0, n_fluid), n_fluid, ahead=True)]
    if n_fluid < n:
        parts.append(_rows(*grid, slice(n_fluid, n), n_fluid, ahead=False))
    idx = jnp.concatenate([p[0] for p in parts])
    n_keep = jnp.concatenate([p[1] for p in parts])
    wet_rows = n_keep[n_fluid:] > 0
    wet = jnp.nonzero(wet_rows, size=spec.wet_capacity, fill_value=n - n_fluid)[0].astype(jnp.int32)

    max_cell = jnp.max(count)
    max_count = jnp.max(n_keep)
    max_wet = jnp.sum(wet_rows, dtype=jnp.int32)
    error = (jnp.where(max_cell > spec.cell_capacity, CELL_OVERFLOW, 0)
             | jnp.where(max_count > spec.max_neighbors, NEIGHBOR_OVERFLOW, 0)
             | jnp.where(max_wet > spec.wet_capacity, WET_OVERFLOW, 0))
    n_builds = jnp.int32(1)
    if previous is not None:
        error = error | previous.error
        max_cell = jnp.maximum(max_cell, previous.max_cell)
        max_count = jnp.maximum(max_count, previous.max_count)
        max_wet = jnp.maximum(max_wet, previous.max_wet)
        n_builds = previous.n_builds + 1
    return NeighborList(idx, wet, x, error.astype(jnp.int32), max_cell, max_count, max_wet, n_builds, active)


@jax.named_scope("neighbors")
def update(spec: NeighborSpec, neighbors: NeighborList, x, active, n_fluid: int) -> NeighborList:
    """Rebuild the Verlet list if an active particle moved more than skin/2 since the last
    build, or a particle was switched on or off (an excluded fluid particle, a crack face
    that opened)."""
    moved2 = jnp.sum((jax.lax.stop_gradient(x) - neighbors.x_ref) ** 2, axis=1)
    moved = jnp.max(jnp.where(active, moved2, 0.0)) > (0.5 * spec.skin) ** 2
    stale = moved | jnp.any(active != neighbors.active_ref)
    return jax.lax.cond(
        stale,
        lambda: build(spec, x, active, n_fluid, neighbors),
        lambda: neighbors,
    )


def allocate(
    x,
    active,
    n_fluid: int,
    *,
    r_cut: float,
    lower,
    upper,
    skin: float | None = None,
    margin: float = 1.5,
    neighbor_margin: float = 1.25,
    wet_margin: float = 2.5,
    cell_capacity: int | None = None,
    max_neighbors: int | None = None,
    wet_capacity: int | None = None,
) -> NeighborSpec:
    """Choose grid and capacities on the host from an initial state.

    The grid spans [lower, upper] (the domain) with cells of side ``r_cut + skin``;
    capacities are the largest counts found, times ``margin`` for a cell (a splash packs
    a cell unevenly) and ``neighbor_margin`` for a neighbour row (a weakly compressible
    fluid compresses by a few per cent, and a half row's count also moves with the
    neighbours' arrangement: the dam break's impacts raise the longest row by 18 % at
    dx 0.06; every pair slot costs the pair pass the same, used or not), and
    ``wet_margin`` for the wall rows with fluid near them, at most all (a flow spreads
    along its walls: the paper's dam break comes to wet 2.2 times the wall rows its column
    stands against at t = 0, the Martin & Moyce column 1.5 times). Explicit capacities
    override; a run that outgrows one raises it (:func:`raised`).
    """
    x = np.asarray(x, dtype=np.float64)
    active = np.asarray(active, dtype=bool)
    skin = 0.25 * r_cut if skin is None else float(skin)
    if r_cut <= 0 or skin < 0:
        raise ValueError(f"r_cut must be positive and skin non-negative, got {r_cut}, {skin}")
    lower = np.asarray(lower, dtype=np.float64)
    upper = np.asarray(upper, dtype=np.float64)
    size = r_cut + skin
    n_cells = tuple(int(v) for v in np.maximum(np.ceil((upper - lower) / size), 1).astype(int))
    ic = np.floor((x[active] - lower) / size).astype(np.int64)
    ok = np.all((ic >= 0) & (ic < np.array(n_cells)), axis=1)
    occupancy = np.bincount(ic[ok, 0] + n_cells[0] * ic[ok, 1], minlength=1)
    densest = int(occupancy.max()) if occupancy.size else 1
    if cell_capacity is None:
        cell_capacity = max(int(math.ceil(margin * densest)), 4)
    elif cell_capacity < densest:
        raise ValueError(f"cell_capacity={cell_capacity} is too small: a cell holds {densest} particles at "
                         f"t = 0; use cell_capacity >= {int(math.ceil(margin * densest))} (None: chosen)")
    n_wall = len(x) - int(n_fluid)
    probe = NeighborSpec(
        tuple(float(v) for v in lower), size, n_cells, float(r_cut), skin,
        int(cell_capacity), 9 * int(cell_capacity), n_wall,
    )
    # One compiled build (op-by-op dispatch would compile each of its operations).
    measured = jax.jit(build, static_argnums=(0, 3))(probe, jnp.asarray(x), jnp.asarray(active), int(n_fluid))
    most = int(measured.max_count)
    if max_neighbors is None:
        max_neighbors = max(int(math.ceil(neighbor_margin * most)), 8)
    elif max_neighbors < most:
        need = int(math.ceil(neighbor_margin * most))
        raise ValueError(f"max_neighbors={max_neighbors} is too small: a particle has {most} neighbours at "
                         f"t = 0; use max_neighbors >= {need} (None: chosen)")
    wet = int(measured.max_wet)
    wet_need = min(int(math.ceil(wet_margin * wet)), n_wall)
    if wet_capacity is None:
        wet_capacity = wet_need
    elif wet_capacity < wet:
        raise ValueError(f"wet_capacity={wet_capacity} is too small: {wet} wall rows have fluid near them at "
                         f"t = 0; use wet_capacity >= {wet_need} (None: chosen)")
    return NeighborSpec(
        probe.lower, size, n_cells, float(r_cut), skin, int(cell_capacity), int(max_neighbors),
        int(wet_capacity),
    )


def _overflows(spec: NeighborSpec, neighbors: NeighborList) -> dict[str, tuple[int, int, int]]:
    """``{capacity: (its value, the largest count seen, the value to use: 1.25 x that)}`` for
    each capacity of ``spec`` that ``neighbors`` exceeded."""
    error = int(neighbors.error)
    seen = {"cell_capacity": (CELL_OVERFLOW, neighbors.max_cell),
            "max_neighbors": (NEIGHBOR_OVERFLOW, neighbors.max_count),
            "wet_capacity": (WET_OVERFLOW, neighbors.max_wet)}
    return {name: (getattr(spec, name), int(count), int(math.ceil(1.25 * int(count))))
            for name, (bit, count) in seen.items() if error & bit}


def check(spec: NeighborSpec, neighbors: NeighborList) -> None:
    """Raise on the host if a capacity was exceeded, naming it and the value to use."""
    what = {"cell_capacity": "a cell held {} particles", "max_neighbors": "a particle had {} neighbors",
            "wet_capacity": "{} wall rows had fluid near them"}
    for name, (value, count, use) in _overflows(spec, neighbors).items():
        raise CapacityError(f"{name}={value} is too small: {what[name].format(count)}; "
                            f"rerun with {name} >= {use}")


#: a run raises an overflowed capacity to at most this many times the one it started with
#: (:func:`raised`): a weakly compressible fluid's counts stay within its density bounds
#: (+-30 %) and a splash's packing; more is particles collapsing onto each other, a failure
RAISE_LIMIT = 2.0


def raised(spec: NeighborSpec, overflowed: NeighborList,
           start: NeighborSpec | None = None) -> dict[str, tuple[int, int]] | None:
    """``{capacity: (old, new)}``: each capacity of ``spec`` that ``overflowed`` exceeded,
    raised to the value :func:`check` names (1.25 times the largest count seen); None
    where a particle capacity would be more than :data:`RAISE_LIMIT` times that of
    ``start`` (the spec the run started with; default ``spec``); the wet wall rows are
    raised as far as the wall goes (they count wall rows, which cannot collapse)."""
    start = spec if start is None else start
    changes = {name: (value, use) for name, (value, _, use) in _overflows(spec, overflowed).items()}
    if any(new > RAISE_LIMIT * getattr(start, name) for name, (_, new) in changes.items()
           if name != "wet_capacity"):
        return None
    return changes


def padded(spec: NeighborSpec, neighbors: NeighborList, n_fluid: int) -> NeighborList:
    """A list that did not overflow, its rows padded to ``spec.max_neighbors`` and its wet
    rows to ``spec.wet_capacity`` (each >= its own; the first ``n_fluid`` rows fluid): the
    list a search with ``spec``'s capacities would have built."""
    n, k = neighbors.idx.shape
    w = neighbors.wet.shape[0]
    if spec.max_neighbors < k or spec.wet_capacity < w:
        raise ValueError(f"cannot pad a list of {k} neighbours a row and {w} wet wall rows to "
                         f"{spec.max_neighbors} and {spec.wet_capacity}")
    idx = jnp.pad(neighbors.idx, ((0, 0), (0, spec.max_neighbors - k)), constant_values=n)
    wet = jnp.pad(neighbors.wet, (0, spec.wet_capacity - w), constant_values=n - n_fluid)
    return neighbors._replace(idx=idx, wet=wet)
