"""The parameter tree: dotted names, validation on concrete and traced values,
a tree that does not match its scene, parameters a scene does not use; gradients that stay
finite at the switching points (coincident particles, a pair at the kernel's cut-off, a
particle on a cell boundary); vmap over parameters."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import water_column

import jaxfsi
from jaxfsi import params as P


def test_dotted_names_get_and_replace_leaves_and_keep_dtypes():
    plate = jaxfsi.scenes.hydrostatic_plate(dx=0.1, water=1.0)
    assert "solid.E" in P.names(plate.params) and "c0" in P.names(plate.params)
    assert float(P.get(plate.params, "solid.E")[0]) == 67.5e9
    changed = P.replace(plate.params, "solid.E", 7e10)
    assert float(changed.solid.E[0]) == 7e10 and changed.solid.E.shape == (1,)
    assert changed.solid.E.dtype == plate.params.solid.E.dtype
    assert plate.params.solid.replace(nu=0.25).nu[0] == 0.25
    with pytest.raises(ValueError, match="no 'E'"):
        P.get(plate.params, "E")  # a coupled scene's modulus is solid.E


@pytest.mark.parametrize("name, value", [("c0", -1.0), ("rho0", 0.0), ("alpha", np.nan), ("solid.nu", 0.5),
                                         ("solid.E", -1.0), ("solid.damping", -1.0)])
def test_out_of_range_parameters_are_refused_naming_them(name, value):
    plate = jaxfsi.scenes.hydrostatic_plate(dx=0.1, water=1.0)
    bad = P.replace(plate.params, name, value)
    with pytest.raises(ValueError, match=f"parameter {name}"):
        jaxfsi.simulate(plate, n_steps=1, params=bad)


def test_an_out_of_range_parameter_under_jit_raises_naming_it():
    scene = water_column()

    @jax.jit
    def mean_density(c0):  # (a result that depends on c0: the guard rides on the value)
        return jnp.mean(jaxfsi.rollout(scene, scene.params.replace(c0=c0), 4)[0].fluid.rho)

    assert float(mean_density(15.0)) > 0
    with pytest.raises((RuntimeError, ValueError), match="parameter c0 must be finite and positive"):
        jax.block_until_ready(mean_density(-15.0))


def test_a_tree_that_does_not_match_the_scene_is_refused():
    plate = jaxfsi.scenes.hydrostatic_plate(dx=0.1, water=1.0)
    with pytest.raises(ValueError, match="does not match"):
        jaxfsi.rollout(plate, jaxfsi.Params(), 2)  # no solid material
    with pytest.raises(TypeError, match="Params"):
        jaxfsi.simulate(water_column(), n_steps=1, params=plate.params.solid)
    two_materials = jaxfsi.Material(E=[1e9, 1e9], nu=[0.3, 0.3], rho=[1e3, 1e3])
    with pytest.raises(ValueError, match="shape"):
        jaxfsi.rollout(plate, plate.params.replace(solid=two_materials), 2)


def test_gradients_stay_finite_at_the_switching_points_and_unused_parameters_get_zero():
    """Coincident particles, a pair exactly at the kernel's cut-off and a particle exactly
    on a cell boundary: the run's gradient w.r.t. every leaf is finite; delta, which a run
    without delta-SPH does not use, gets an exact (documented) zero."""
    scene = water_column(delta_sph=False)
    S = scene.fluid.structure
    x = np.asarray(scene.fluid.x).copy()
    x[1] = x[0]  # coincident
    r_cut = S.kernel.support * S.h
    x[11] = x[10] + np.array([r_cut, 0.0])  # exactly at the cut-off
    cell, lower = S.spec.cell_size, np.asarray(S.spec.lower)
    x[20] = lower + cell * np.ceil((x[20] - lower) / cell)  # on a cell corner
    moved = eqx.tree_at(lambda s: s.fluid.x, scene, jnp.asarray(x, scene.fluid.x.dtype))
    grad = jax.jit(jax.grad(lambda p: jnp.sum(jaxfsi.rollout(moved, p, 10)[1].observers["p1"])))(moved.params)
    assert all(np.all(np.isfinite(np.asarray(g))) for g in jax.tree.leaves(grad))
    assert float(grad.c0) != 0.0
    assert float(grad.delta) == 0.0


def test_vmap_over_parameters_is_the_runs_one_by_one():
    scene = water_column()
    c0 = jnp.asarray([12.0, 18.0])

    def p1(c):
        return jaxfsi.rollout(scene, scene.params.replace(c0=c), 10)[1].observers["p1"]

    batched = jax.jit(jax.vmap(p1))(c0)
    for k in range(2):
        np.testing.assert_allclose(np.asarray(batched[k]), np.asarray(jax.jit(p1)(c0[k])), rtol=1e-10,
                                   atol=1e-8)
