"""Walls as boundary particles (:mod:`jaxfsi.sph.walls`): a particle that crossed a wall's
face is put back out through it, one beside a body's convex corner is not; the rates' own
pairs find the same crossings; the passes over the wet wall rows alone are those over
all."""

import jax.numpy as jnp
import numpy as np

import jaxfsi
from jaxfsi import driver
from jaxfsi.params import Params
from jaxfsi.sph import fluid
from jaxfsi.sph import step as sph_step
from jaxfsi.sph.kernels import ModifiedGaussian
from jaxfsi.sph.walls import WallState, crossing, keep_out


def test_keep_out_puts_back_a_crossing_but_not_a_particle_beside_a_convex_corner():
    # The free end (normal -y) of a body x >= 0, y >= 0: its first-layer particle at
    # (dx/2, dx/2). A particle 0.2 dx inside goes back out through the face (by the margin);
    # one beside the body's corner (x < 0, in front of its side face), though "behind" the
    # end's plane, stays where it is.
    dx, margin = 0.01, 1e-5
    wall = WallState(x=jnp.array([[0.5 * dx, 0.5 * dx]]), v=jnp.zeros((1, 2)),
                     normal=jnp.array([[0.0, -1.0]]), size=jnp.array([dx * dx]), depth=jnp.array([0.5 * dx]),
                     a=jnp.zeros((1, 2)), reach=jnp.array([1.0]))
    x = jnp.array([[0.5 * dx, 0.2 * dx], [-0.4 * dx, 1.5 * dx]])
    v = jnp.array([[0.0, 0.3], [0.0, -0.3]])
    idx_wall = jnp.array([[0, 1]])  # the wall row's fluid neighbours
    s, row = crossing(x, wall, idx_wall, 2, dx)
    x_new, v_new, _ = keep_out(x, v, wall, s, row, margin)
    np.testing.assert_allclose(x_new[0], [0.5 * dx, -margin], atol=1e-15)
    np.testing.assert_allclose(v_new[0], [0.0, 0.0], atol=1e-15)  # no velocity into the wall is left
    np.testing.assert_array_equal(x_new[1], x[1])
    np.testing.assert_array_equal(row, [0, 1])
    # The rates' own pairs find the same crossings (the leapfrog's keep-out takes them there).
    P = fluid.Particles(
        x=jnp.concatenate([x, wall.x]), v=jnp.concatenate([v, wall.v]), rho=jnp.full(3, 1000.0),
        p=jnp.zeros(3), m=jnp.full(3, 0.1), active=jnp.ones(3, bool),
        normal=jnp.concatenate([jnp.zeros((2, 2)), wall.normal]), length=jnp.zeros(3),
        depth=jnp.concatenate([jnp.zeros(2), wall.depth]), reach=jnp.concatenate([jnp.zeros(2), wall.reach]))
    found = fluid.rates(ModifiedGaussian(), dx, Params(rho0=1000.0, c0=20.0), P, jnp.array([[3], [3]]),
                        idx_wall, delta_sph=False, surface_walls=False, spacing=dx).crossing
    np.testing.assert_allclose(found[0], s, atol=1e-15)
    np.testing.assert_array_equal(found[1], row)


def test_the_pair_passes_over_the_wet_wall_rows_alone_change_nothing():
    # The step evaluates only the wall rows that list a fluid neighbour (the dam break's
    # walls are mostly dry): its rates, wall pressure, reactions and crossings must be
    # those of the passes over every wall row, to the bit.
    scene = jaxfsi.scenes.dam_break(dx=0.06)
    S, params = scene.fluid.structure, scene.params
    run, _, state, _ = driver.compiled(scene, None, 150)
    state = run(state)[0]  # the surge on the floor
    f, wall, nf = state.fluid, state.wall, S.n_fluid
    nbr = f.neighbors
    assert S.spec.wet_capacity < S.n_wall and 0 < int(nbr.max_wet) <= S.spec.wet_capacity

    def rates(P, idx_f, idx_w):
        return fluid.rates(S.kernel, S.h, params, P, idx_f, idx_w, delta_sph=S.delta_sph, surface_walls=False,
                           spacing=S.dx, reactions=True, laminar_viscosity=S.laminar_viscosity)

    every = sph_step.particles(S, params, f.x, f.v, f.rho, f.active, scene.fluid.volume, wall, nbr.idx[nf:])
    full = rates(every, nbr.idx[:nf], nbr.idx[nf:])
    idx_f, idx_w, wet = sph_step.wet_rows(S, nbr, wall)
    P = sph_step.particles(S, params, f.x, f.v, f.rho, f.active, scene.fluid.volume, wet, idx_w)
    out = rates(P, idx_f, idx_w)
    np.testing.assert_array_equal(out.dv, full.dv)
    np.testing.assert_array_equal(out.drho, full.drho)
    rows = np.asarray(nbr.wet)[np.asarray(nbr.wet) < S.n_wall]
    dry = np.setdiff1d(np.arange(S.n_wall), rows)
    for mine, theirs in ((P.p[nf:], every.p[nf:]), (out.reaction, full.reaction)):
        np.testing.assert_array_equal(np.asarray(mine)[:len(rows)], np.asarray(theirs)[rows])
        assert not np.any(np.asarray(theirs)[dry])  # a dry row adds nothing
    s, row = out.crossing
    np.testing.assert_array_equal(s, full.crossing[0])
    np.testing.assert_array_equal(np.append(rows, S.n_wall)[np.minimum(row, len(rows))], full.crossing[1])
