"""Walls as boundary particles (:mod:`jaxfsi.sph.walls`): a particle that crossed a wall's
face is put back out through it, one beside a body's convex corner is not; the rates' own
pairs find the same crossings."""

import jax.numpy as jnp
import numpy as np

from jaxfsi.params import Params
from jaxfsi.sph import fluid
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
