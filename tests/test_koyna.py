"""The Koyna dam's section under its weight and 100 m of water (issue 6): the loads
balance, and the hydrostatic load alone leaves the neck in compression, far below the
concrete's 3 MPa tensile strength (beam theory at the 66.5 m section: -0.12 MPa at the
upstream face), so the fracture scene must drive the crack by an overload."""

import jax
import numpy as np
import pytest

from jaxfsi.nmm import elastic, fracture
from jaxfsi.nmm import run as nmm_run
from jaxfsi.scenes.koyna_dam import CONCRETE, NECK, VERTICES, koyna_dam_static


def _area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def test_hydrostatic_load_leaves_the_neck_in_compression():
    scene = koyna_dam_static(2.0)
    p = scene.params
    f = np.asarray(nmm_run.external_force(scene, p))  # constant covers: the resultant per axis
    thrust = 1000.0 * 9.81 * 100.0 ** 2 / 2
    weight = CONCRETE["rho"] * 9.81 * _area(VERTICES)
    assert f[:, 0].sum() == pytest.approx(thrust, rel=1e-12)
    assert f[:, 1].sum() == pytest.approx(-weight, rel=1e-12)
    state, record = jax.jit(nmm_run.static)(scene, p)
    assert bool(record.info.converged)
    Q = scene.quadrature
    stress = elastic.stress(scene.structure.model, p, Q, state.solid.u)
    s1 = np.asarray(fracture.principal(stress)[0])
    nodes = scene.cover.mesh.nodes[scene.cover.patch_node][np.asarray(Q.patches[:, 0])]
    x = np.asarray(Q.rel[:, 0, :]) + nodes
    tip = np.array([scene.get("mesh_size"), NECK])
    near = (np.linalg.norm(x - tip, axis=1) < 5.0) & (np.asarray(Q.weight) > 0)
    assert near.sum() > 20
    assert float(s1[near].max()) < 0.0  # measured -0.076 MPa: compression, t0 = 3 MPa
