"""Cell list against brute force, and overflow reported (after PySPH's NNPS tests)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.errors import CapacityError
from jaxfsi.sph import neighbors

R_CUT = 0.1
_build = jax.jit(neighbors.build, static_argnums=(0, 3))  # compiled, as the step runs it


def _brute(x, active, n_fluid, r):
    """Each row's listed neighbours by brute force: the fluid (the first ``n_fluid``) within
    r, a fluid row's only after it (larger x, then index), so each pair is listed once."""
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    n = len(x)
    is_fluid = np.arange(n) < n_fluid
    after = (x[None, :, 0] > x[:, None, 0]) | ((x[None, :, 0] == x[:, None, 0]) &
                                                (np.arange(n)[None] > np.arange(n)[:, None]))
    ok = (d < r) & active[:, None] & active[None] & is_fluid[None] & (~is_fluid[:, None] | after)
    np.fill_diagonal(ok, False)
    return [set(np.nonzero(row)[0].tolist()) for row in ok]


def _pairs(rows):
    """The unordered pairs a list holds, and how many times each."""
    pairs = [frozenset((i, j)) for i, row in enumerate(rows) for j in row]
    return set(pairs), len(pairs)


def _listed(nl, n):
    idx = np.asarray(nl.idx)
    return [set(row[row < n].tolist()) for row in idx]


def _spec(x, active, n_fluid, **kw):
    return neighbors.allocate(x, active, n_fluid, r_cut=R_CUT, lower=(0.0, 0.0),
                              upper=(1.0, 1.0), **kw)


def _cases():
    rng = np.random.default_rng(0)
    g = (np.arange(20) + 0.5) / 20
    lattice = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    one_cell = 0.5 + 0.02 * rng.random((40, 2))
    coincident = np.repeat(rng.random((15, 2)), 3, axis=0)
    empty_region = rng.random((300, 2)) * np.array([1.0, 0.3])  # top 70% empty
    return {
        "random": rng.random((400, 2)),
        "lattice": lattice,
        "all_in_one_cell": one_cell,
        "coincident": coincident,
        "empty_region": empty_region,
    }


@pytest.mark.parametrize("name", list(_cases()))
def test_cell_list_equals_brute_force(name):
    x = _cases()[name]
    n = len(x)
    rng = np.random.default_rng(1)
    active = rng.random(n) > 0.1
    n_fluid = int(0.7 * n)
    is_fluid = np.arange(n) < n_fluid
    spec = _spec(x, active, n_fluid)
    nl = _build(spec, jnp.asarray(x), jnp.asarray(active), n_fluid)
    assert int(nl.error) == 0
    r_list = spec.r_cut + spec.skin
    listed = _listed(nl, n)
    assert listed == _brute(x, active, n_fluid, r_list)
    # every pair with a fluid end, both active, within r_list, listed exactly once
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    near = (d < r_list) & active[:, None] & active[None] & (is_fluid[:, None] | is_fluid[None])
    truth = {frozenset((i, j)) for i, j in zip(*np.nonzero(np.triu(near, 1)))}
    held, count = _pairs(listed)
    assert held == truth and count == len(truth)
    # the wet wall rows: those that list a fluid neighbour, in order, then the padding
    wet, n_wall = np.asarray(nl.wet), n - n_fluid
    expected = [k for k, row in enumerate(listed[n_fluid:]) if row]
    assert wet[:len(expected)].tolist() == expected and np.all(wet[len(expected):] == n_wall)


def test_wet_rows_past_their_capacity_are_reported_with_the_value_to_use():
    # Fluid spread along the whole floor wets every wall row: a search sized for a third
    # of them flags the overflow, and the run raises the capacity to 1.25 x the need seen
    # (past twice the capacity it started with: wall rows do not collapse).
    g = (np.arange(40) + 0.5) / 40
    fluid = np.stack([g, np.full(40, 0.05)], axis=1)
    wall = np.stack([g, np.full(40, 0.0)], axis=1)
    x, ones = np.concatenate([fluid, wall]), np.ones(80, bool)
    spec = dataclasses.replace(_spec(x, ones, 40), wet_capacity=13)
    nl = _build(spec, jnp.asarray(x), jnp.asarray(ones), 40)
    assert int(nl.error) == neighbors.WET_OVERFLOW and int(nl.max_wet) == 40
    with pytest.raises(CapacityError, match=r"wet_capacity=13 is too small: 40 wall rows"):
        neighbors.check(spec, nl)
    assert neighbors.raised(spec, nl) == {"wet_capacity": (13, 50)}


def test_verlet_list_stays_complete_as_particles_move():
    rng = np.random.default_rng(2)
    x = 0.2 + 0.6 * rng.random((300, 2))
    active = np.ones(300, bool)
    spec = _spec(x, active, 300)
    nl = _build(spec, jnp.asarray(x), jnp.asarray(active), 300)
    update = jax.jit(neighbors.update, static_argnums=(0, 4))  # one compile, not 30 op-by-op passes
    builds = []
    for _ in range(30):
        x = x + 0.004 * rng.standard_normal(x.shape)
        nl = update(spec, nl, jnp.asarray(x), jnp.asarray(active), 300)
        held, _ = _pairs(_listed(nl, 300))
        truth, _ = _pairs(_brute(x, active, 300, R_CUT))
        assert truth <= held  # every pair within the support, in the row of one end or the other
        builds.append(int(nl.n_builds))
    assert 1 < builds[-1] < 30  # rebuilt when needed, not every step


def _spread(n):
    """``n`` particles on a lattice over the unit square: a few neighbours each."""
    side = int(np.ceil(np.sqrt(n)))
    g = (np.arange(side) + 0.5) / side
    return np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)[:n]


def test_a_capacity_below_the_initial_need_is_refused_before_any_search_runs():
    rng = np.random.default_rng(3)
    x = 0.5 + 0.05 * rng.random((50, 2))
    ones = np.ones(50, bool)
    with pytest.raises(ValueError, match=r"max_neighbors=10 is too small: a particle has 49 neighbours"):
        _spec(x, ones, 50, max_neighbors=10)
    with pytest.raises(ValueError, match=r"cell_capacity=4 is too small: a cell holds 50 particles"):
        _spec(x, ones, 50, cell_capacity=4)


def test_neighbor_overflow_is_reported_with_the_value_to_use():
    rng = np.random.default_rng(3)
    ones = np.ones(50, bool)
    spec = _spec(_spread(50), ones, 50, max_neighbors=32, cell_capacity=60)
    x = 0.5 + 0.05 * rng.random((50, 2))  # crowded after the search was sized
    nl = _build(spec, jnp.asarray(x), jnp.asarray(ones), len(ones))
    assert int(nl.error) == neighbors.NEIGHBOR_OVERFLOW
    with pytest.raises(CapacityError, match=r"max_neighbors=32 is too small: .*49"):
        neighbors.check(spec, nl)
    # raised to 1.25 x the need seen; the list of a search that had that capacity padded to it
    assert neighbors.raised(spec, nl) == {"max_neighbors": (32, 62)}
    wide = dataclasses.replace(spec, max_neighbors=62)
    full = _build(wide, jnp.asarray(x), jnp.asarray(ones), len(ones))
    assert int(full.error) == 0 and _listed(full, 50) == _brute(x, ones, 50, R_CUT + spec.skin)
    calm = _build(spec, jnp.asarray(_spread(50)), jnp.asarray(ones), len(ones))
    grown = neighbors.padded(wide, calm, len(ones))
    assert np.array_equal(grown.idx, _build(wide, jnp.asarray(_spread(50)), jnp.asarray(ones),
                                            len(ones)).idx)


def test_a_collapse_is_not_raised_for():
    """Past RAISE_LIMIT times the capacity the run started with, the particles have collapsed
    onto each other: no raise, from the run's first capacity or from one raised since."""
    ones = np.ones(200, bool)
    spec = _spec(_spread(200), ones, 200, cell_capacity=4)
    crowd = 0.55 + 0.01 * np.random.default_rng(4).random((200, 2))
    nl = _build(spec, jnp.asarray(crowd), jnp.asarray(ones), len(ones))
    assert int(nl.error) & neighbors.CELL_OVERFLOW and neighbors.raised(spec, nl) is None
    assert neighbors.raised(dataclasses.replace(spec, cell_capacity=150), nl, start=spec) is None


def test_cell_overflow_is_reported_with_the_value_to_use():
    rng = np.random.default_rng(4)
    ones = np.ones(200, bool)
    x = _spread(200)
    spec = _spec(x, ones, 200, cell_capacity=4)
    crowd = x.copy()
    crowd[:30] = 0.55 + 0.01 * rng.random((30, 2))
    nl = _build(spec, jnp.asarray(crowd), jnp.asarray(ones), len(ones))
    assert int(nl.error) & neighbors.CELL_OVERFLOW
    with pytest.raises(CapacityError, match=r"cell_capacity=4 is too small"):
        neighbors.check(spec, nl)
