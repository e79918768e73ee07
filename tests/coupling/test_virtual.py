"""Virtual particles on a solid's wetted boundary (:mod:`jaxfsi.coupling.virtual`): they
follow the solid and turn with it, spread eq. 10's pressure loads to its patches with their
resultant, act on their own side of a thin solid only, and give the water's impedance rho
c per unit length along the normal."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import block

import jaxfsi
from jaxfsi import coupling
from jaxfsi.nmm import cover as nmm_cover
from jaxfsi.nmm import elastic
from jaxfsi.nmm.model import SolidModel
from jaxfsi.params import Params
from jaxfsi.sph import fluid
from jaxfsi.sph.kernels import ModifiedGaussian


def test_virtual_particles_follow_the_solid_and_turn_with_it():
    body, model = block()
    iface = coupling.interface(body, [np.array([[0.0, 0.0], [1.0, 0.0]])], 0.05)  # top face, normal +y
    assert iface.n_virtual == 20 and np.allclose(iface.normal0, [0.0, 1.0])
    # A rigid rotation by theta about the origin plus a translation: linear covers
    # reproduce it exactly (d = R x_i - x_i + c, A = R - I).
    theta, c = 0.3, np.array([0.01, -0.02])
    R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    x = body.mesh.nodes[body.patch_node]
    u = np.concatenate([x @ R.T - x + c, np.broadcast_to((R - np.eye(2)).ravel(), (len(x), 4))], axis=1)
    v = np.zeros_like(u)
    v[:, 0] = 2.0  # a uniform velocity
    wall = coupling.virtual_wall(model, iface, jnp.asarray(u), jnp.asarray(v), jnp.zeros_like(jnp.asarray(u)))
    np.testing.assert_allclose(wall.x, np.asarray(iface.x0) @ R.T + c, atol=1e-12)
    np.testing.assert_allclose(wall.normal, np.broadcast_to(R @ [0.0, 1.0], (20, 2)), atol=1e-12)
    np.testing.assert_allclose(wall.v, np.broadcast_to([2.0, 0.0], (20, 2)), atol=1e-12)


def test_pressure_loads_are_eq_10_and_spread_to_the_patches_with_their_resultant():
    body, model = block()
    iface = coupling.interface(body, [np.array([[0.0, 0.0], [1.0, 0.0]])], 0.05)
    zero = jnp.zeros((body.n_patches, 6))
    wall = coupling.virtual_wall(model, iface, zero, zero, zero)
    p = jnp.linspace(1.0e3, 2.0e3, iface.n_virtual)
    forces = coupling.pressure_loads(wall, p)
    np.testing.assert_allclose(forces[:, 1], -p * 0.05)  # F = -P h n, n = +y
    f = coupling.generalised_force(model, iface, forces, body.n_patches)
    # The translation DOFs collect the resultant (partition of unity).
    np.testing.assert_allclose(jnp.sum(f[:, :2], axis=0), jnp.sum(forces, axis=0), rtol=1e-12)


def test_each_face_of_a_thin_solid_acts_on_its_own_side_only():
    # A plate two spacings thick, wetted above and below, with Adami dummy particles: each
    # face gets its own full layers (overlapping inside the plate and beyond it), and
    # neither its pressure nor its force reaches the fluid on the other side.
    dx, support = 0.01, 0.03
    mesh = nmm_cover.structured_mesh((0, -2 * dx), (0.2, 0), dx)
    body = nmm_cover.build_cover(mesh, jaxfsi.rectangle(0, -2 * dx, 0.2, 0))
    top, bottom = np.array([[0.0, 0.0], [0.2, 0.0]]), np.array([[0.2, -2 * dx], [0.0, -2 * dx]])
    iface = coupling.interface(body, [top, bottom], dx, jaxfsi.DummyParticles(), support)
    up = np.asarray(iface.normal0)[:, 1] > 0
    assert up.sum() == (~up).sum() == 3 * 20
    np.testing.assert_allclose(iface.reach, dx)  # half the plate's thickness
    zero = jnp.zeros((body.n_patches, 6))
    wall = coupling.virtual_wall(SolidModel(order=1, plane="strain"), iface, zero, zero, zero)
    xs = np.arange(0.005, 0.2, dx)
    x_above = np.stack([xs, np.full(20, 0.5 * dx)], axis=1)
    x_below = np.stack([xs, np.full(20, -2.5 * dx)], axis=1)
    x_f = jnp.asarray(np.concatenate([x_below, x_above]))  # the rows below first
    p_f = jnp.asarray(np.r_[np.full(20, 100.0), np.full(20, 800.0)])
    kernel, h = ModifiedGaussian(), 4 * dx / 3  # the deepest layer within reach of its fluid
    params = Params(rho0=1000.0, c0=20.0, alpha=0.0, gravity=(0.0, 0.0))
    rho_f = jnp.full(40, 1000.0)
    idx = jnp.asarray(np.tile(np.arange(40), (iface.n_virtual, 1)))
    p_w = jaxfsi.DummyParticles().pressure(kernel, h, params, wall, x_f, p_f, rho_f, jnp.ones(40, bool), idx)
    np.testing.assert_allclose(p_w[up], 800.0, rtol=1e-12)  # no gravity: the mean of its side's fluid
    np.testing.assert_allclose(p_w[~up], 100.0, rtol=1e-12)

    def below_rates(rows):
        nw = int(rows.sum())
        P = fluid.Particles(
            x=jnp.concatenate([x_f, wall.x[rows]]), v=jnp.zeros((40 + nw, 2)),
            rho=jnp.concatenate([rho_f, jnp.full(nw, 1000.0)]), p=jnp.concatenate([p_f, p_w[rows]]),
            m=jnp.full(40 + nw, 0.1), active=jnp.ones(40 + nw, bool),
            normal=jnp.concatenate([jnp.zeros((40, 2)), wall.normal[rows]]), length=jnp.zeros(40 + nw),
            depth=jnp.concatenate([jnp.zeros(40), wall.depth[rows]]),
            reach=jnp.concatenate([jnp.zeros(40), wall.reach[rows]]))
        # the rows below: their fluid pairs each listed once; the wall rows list the fluid below
        half = np.array([[j if j > i else 40 + nw for j in range(20)] for i in range(20)])
        fluid_rows = jnp.asarray(np.concatenate([half, np.full((20, 20), 40 + nw)]))
        wall_rows = jnp.asarray(np.tile(np.arange(20), (nw, 1)))
        return fluid.rates(kernel, h, params, P, fluid_rows, wall_rows, delta_sph=False, surface_walls=False,
                           spacing=dx)[0][:20]

    pushed = below_rates(np.ones(iface.n_virtual, bool))
    assert float(jnp.min(pushed[:, 1])) < -1.0  # the lower face pushes its fluid down ...
    np.testing.assert_allclose(pushed, below_rates(~up), rtol=1e-12, atol=1e-12)  # ... the upper adds nothing


@pytest.mark.parametrize("wall_model", [jaxfsi.VirtualParticles(), jaxfsi.DummyParticles()])
def test_impedance_is_rho_c_per_unit_length_along_the_normal(wall_model):
    # a uniform velocity of the block (1 m of wetted top face, normal +y) meets rho0 c0 v_n
    # per unit length: the translation DOFs collect rho0 c0 L v_y, nothing along the face
    body, model = block()
    dx, support = 0.05, 0.15
    iface = coupling.interface(body, [np.array([[0.0, 0.0], [1.0, 0.0]])], dx, wall_model, support)
    length = wall_model.boundary_length(iface.size, dx, support)
    assert float(jnp.sum(length)) == pytest.approx(1.0)
    ne = body.element_patches.shape[0]
    Z = jax.jit(lambda: coupling.impedance(model, iface, 1000.0, 20.0, length, ne))()
    for v, expected in (([0.0, 0.5], [0.0, 1000.0 * 20.0 * 0.5]), ([2.0, 0.0], [0.0, 0.0])):
        w = jnp.zeros((body.n_patches, 6)).at[:, :2].set(jnp.asarray(v))
        f = elastic.apply_elements(Z, jnp.asarray(body.element_patches), w)
        np.testing.assert_allclose(jnp.sum(f[:, :2], axis=0), expected, atol=1e-9)
