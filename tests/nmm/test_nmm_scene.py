"""The solid part of a scene (:mod:`jaxfsi.nmm.scene`, through
:func:`jaxfsi.make_solid_scene`): spare capacity is masked and changes nothing; bad
materials and a body free to move are refused."""

import jax
import numpy as np
import pytest
from helpers import point_loaded

import jaxfsi
from jaxfsi.nmm import elastic
from jaxfsi.nmm import step as nmm_step
from jaxfsi.scenes.cantilever import cantilever


def test_spare_capacity_is_masked_and_changes_nothing():
    base = cantilever(mesh_size=0.05, order=0)
    spare = point_loaded(base, spare_patches=7, spare_elements=5)
    plain = point_loaded(base)
    s_state, s_rec = jax.jit(nmm_step.static)(spare.solid, spare.params)
    p_state, p_rec = jax.jit(nmm_step.static)(plain.solid, plain.params)
    assert s_state.motion.u.shape[0] == p_state.motion.u.shape[0] + 7
    np.testing.assert_allclose(np.asarray(s_rec.probes), np.asarray(p_rec.probes), rtol=1e-9)
    assert np.all(np.asarray(s_state.motion.u)[-7:] == 0)


def test_bad_material_and_free_bodies_are_refused():
    with pytest.raises(ValueError, match="Poisson"):
        elastic.Material(E=1e9, nu=0.5, rho=1000)
    with pytest.raises(ValueError, match="Young"):
        elastic.Material(E=0.0, nu=0.3, rho=1000)
    scene = cantilever(mesh_size=0.05)
    with pytest.raises(ValueError, match="free to move"):
        jaxfsi.make_solid_scene("free", cover=scene.solid.cover, model=scene.solid.structure.model,
                                 material=scene.params, fixed=np.zeros(scene.solid.u0.shape, bool))
