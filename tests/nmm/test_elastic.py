"""NMM elasticity (:mod:`jaxfsi.nmm.elastic`) against exact references: the patch test, the
stiffness's symmetry and null space (the rigid modes; and the linear dependence of first-
order covers), stress recovery at a point against beam theory; the points made in the
step equal the host's."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import stiffness

import jaxfsi
from jaxfsi.nmm import dynamics, elastic
from jaxfsi.nmm import scene as nmm_scene
from jaxfsi.nmm import step as nmm_step
from jaxfsi.nmm.model import SolidModel
from jaxfsi.scenes.cantilever import cantilever
from jaxfsi.scenes.shared import clamped_beam

E, NU = 7.0e10, 0.3


def _uniaxial_scene(order, conforming):
    """A 1 x 0.5 m plate on rollers at x = 0, pulled by sigma_xx = s at x = 1."""
    model = SolidModel(order=order, plane="stress")
    c, _ = clamped_beam(1.0, 0.5, 0.125, conforming, model)  # the cover only: rollers below
    x_node = c.mesh.nodes[c.patch_node]
    fixed = np.zeros((c.n_patches, model.dofs_per_patch), bool)
    on_axis = np.abs(x_node[:, 0]) < 1e-12
    fixed[on_axis, 0] = True
    if order == 1:
        # All gradient DOFs on the axis: a linear partition of unity reproduces the linear
        # field from the nodal DOFs alone, and the gradient DOFs carry null modes (the same
        # A on every patch moves nothing) that fixing them on one line removes, as a clamp
        # does; left in, CG meets rtol 1e-13 or not by round-off.
        fixed[on_axis, 2:6] = True
    pin = int(np.nonzero(on_axis)[0][0])
    fixed[pin, 1] = True
    s = 1.0e6
    load = nmm_scene.edge_load(c, (1, 0), (1, 0.5), lambda t: np.stack([0 * t + s, 0 * t], 1))
    probes = [(f"p{k}", p) for k, p in enumerate(np.random.default_rng(1).uniform((0, 0), (1, 0.5), (20, 2)))]
    scene = jaxfsi.make_solid_scene("uniaxial", cover=c, model=model, material=elastic.Material(
        E=E, nu=NU, rho=1.0), fixed=fixed, loads=[load], probes=probes,
        options=dynamics.SolverOptions(rtol=1e-13))
    x = np.array([p for _, p in probes])
    exact = np.stack([s / E * x[:, 0], -NU * s / E * (x[:, 1] - x_node[pin, 1])], 1)
    return scene, exact


@pytest.mark.parametrize("order", [0, 1])
@pytest.mark.parametrize("conforming", [True, False])
def test_patch_test_reproduces_a_linear_field_to_round_off(order, conforming):
    scene, exact = _uniaxial_scene(order, conforming)
    state, record = jax.jit(nmm_step.static)(scene.solid, scene.params)
    assert bool(record.info.converged)
    err = np.max(np.abs(np.asarray(record.probes) - exact)) / np.max(np.abs(exact))
    assert err < 1e-10
    # the probes' stress: the uniaxial s, no transverse or shear stress
    np.testing.assert_allclose(np.asarray(record.stress), np.tile([1.0e6, 0.0, 0.0], (20, 1)), atol=1e-4)


@pytest.mark.parametrize("conforming", [True, False])
def test_stiffness_symmetric_semidefinite_with_exactly_the_rigid_modes(conforming):
    scene, _ = _uniaxial_scene(0, conforming)
    K = stiffness(scene)
    scale = np.abs(K).max()
    assert np.abs(K - K.T).max() <= 1e-13 * scale
    ev = np.linalg.eigvalsh(K) / np.linalg.eigvalsh(K)[-1]
    assert ev[0] > -1e-13
    assert np.sum(ev < 1e-10) == 3 and ev[3] > 1e-6
    # The rigid modes are in the null space.
    modes = nmm_scene.rigid_modes(scene.solid.cover, scene.solid.structure.model).reshape(3, -1)
    assert np.abs(K @ modes.T).max() <= 1e-12 * scale


def test_first_order_covers_null_space_is_rigid_modes_plus_the_linear_dependence():
    scene, _ = _uniaxial_scene(1, True)
    K = stiffness(scene)
    n, k = scene.solid.u0.shape
    model = scene.solid.structure.model

    def m(v):
        return elastic.mass_times(model, scene.params, scene.solid.quadrature, v.reshape(n, k)).reshape(-1)

    M = np.asarray(jax.jacfwd(m)(jnp.zeros(n * k)))
    null_k = np.sum(np.linalg.eigvalsh(K) < 1e-10 * np.linalg.eigvalsh(K)[-1])
    null_m = np.sum(np.linalg.eigvalsh(M) < 1e-10 * np.linalg.eigvalsh(M)[-1])
    # Modes with zero displacement (the PU's linear dependence, e.g. A_i = B for all i)
    # have zero mass and zero strain; besides them only the three rigid modes.
    assert null_m >= 4 and null_k == null_m + 3


def test_stress_recovery_at_a_point_against_beam_theory():
    scene = cantilever(mesh_size=0.0125)
    state, _ = jax.jit(nmm_step.static)(scene.solid, scene.params)
    x, y = 0.5, 0.075  # mid-span, a quarter height above the neutral axis
    solid = scene.solid
    sigma = elastic.stress(solid.structure.model, scene.params, elastic.probe(solid.cover, [[x, y]]),
                           state.motion.u)
    load, height = 1.0e3, 0.1
    beam = load * (1.0 - x) * (y - height / 2) / (height ** 3 / 12)  # M y / I, tension on top
    assert float(sigma[0, 0, 0]) == pytest.approx(beam, rel=0.02)


def test_points_made_in_the_step_equal_the_hosts():
    """The traced points of a piece (weight functions, gradients, offsets) equal the host's
    :func:`elastic.points` at the same positions."""
    from jaxfsi.nmm import cover, elastic

    body = cover.build_cover(cover.structured_mesh((0.0, 0.0), (2.0, 1.0), 0.5),
                             np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]))
    e = 5
    t = body.element_triangle[e]
    corners = body.mesh.nodes[body.mesh.triangles[t]]
    x = corners.mean(axis=0) + np.array([[0.01, -0.02], [-0.03, 0.01]])
    host = elastic.points(body, x, np.full(2, e), np.array([0.1, 0.2]))
    traced = jax.jit(elastic.points_in_triangle)(body.weights[t], corners, body.element_patches[e],
                                                 body.element_material[e], e, x, np.array([0.1, 0.2]))
    for a, b in zip(jax.tree.leaves(host), jax.tree.leaves(traced)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-14)
