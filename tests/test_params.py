"""The parameter tree: dotted names, validation on concrete and traced values,
a tree that does not match its scene, parameters a scene does not use, sensors outside the
body or the domain; gradients that stay finite at the switching points (coincident
particles, a pair at the kernel's cut-off, a particle on a cell boundary, CG with a zero
right-hand side, a tiny cotangent in float32); vmap over parameters."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfsi
from jaxfsi import params as P
from jaxfsi.nmm import cg


def _column(delta_sph=True, observers=None):
    tank = np.array([[0.0, 0.6], [0.0, 0.0], [0.5, 0.0], [0.5, 0.6]])
    return jaxfsi.make_scene(
        "column", dx=0.025, fluid=[jaxfsi.rectangle(0.0, 0.0, 0.2, 0.3)], walls=[tank], lower=(-0.1, -0.1),
        upper=(0.6, 0.7), params=jaxfsi.Params(c0=15.0, alpha=0.05), v_ref=2.0, t_end=0.05,
        sph=jaxfsi.SPHOptions(delta_sph=delta_sph),
        observers=observers or [("p1", jaxfsi.PressureProbe(((0.0, 0.05),)))])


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
    scene = _column()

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
        jaxfsi.simulate(_column(), n_steps=1, params=plate.params.solid)
    two_materials = jaxfsi.Material(E=[1e9, 1e9], nu=[0.3, 0.3], rho=[1e3, 1e3])
    with pytest.raises(ValueError, match="shape"):
        jaxfsi.rollout(plate, plate.params.replace(solid=two_materials), 2)


def test_sensors_outside_the_domain_or_the_body_are_refused():
    with pytest.raises(ValueError, match="outside the domain"):
        _column(observers=[("p", jaxfsi.PressureProbe(((2.0, 0.05),)))])
    beam = jaxfsi.scenes.cantilever(mesh_size=0.05)
    with pytest.raises(ValueError, match="outside the body"):
        jaxfsi.make_solid_scene("beam", cover=beam.solid.cover, model=beam.solid.structure.model,
                                        material=beam.params, fixed=~np.asarray(beam.solid.free, bool),
                                        probes=[("off", (0.5, 0.3))])


def test_gradients_stay_finite_at_the_switching_points_and_unused_parameters_get_zero():
    """Coincident particles, a pair exactly at the kernel's cut-off and a particle exactly
    on a cell boundary: the run's gradient w.r.t. every leaf is finite; delta, which a run
    without delta-SPH does not use, gets an exact (documented) zero."""
    scene = _column(delta_sph=False)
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


def test_a_static_solve_with_a_zero_load_has_a_finite_zero_gradient():
    beam = jaxfsi.scenes.cantilever(mesh_size=0.05, load=0.0)
    grad = jax.jit(jax.grad(lambda p: jaxfsi.rollout(beam, p, 1)[1].solid.probes[0, 0, 1]))(beam.params)
    assert np.all(np.isfinite(np.asarray(grad.E))) and float(grad.E[0]) == 0.0


def test_cg_adjoint_with_a_tiny_cotangent_in_float32():
    """Reverse mode solves the transposed system for the cotangent: at 1e-30 in float32 it
    must neither stop at zero iterations with a wrong answer nor divide by zero."""
    A = jnp.asarray([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]], jnp.float32)
    b = jnp.asarray([1.0, 2.0, 3.0], jnp.float32)

    def solve(scale):
        return cg.solve(lambda v: scale * (A @ v), b, lambda r: r, rtol=1e-6)[0]

    x, pullback = jax.vjp(solve, jnp.float32(1.0))
    cotangent = jnp.asarray([1e-30, -2e-30, 0.5e-30], jnp.float32)
    (g,) = pullback(cotangent)
    exact = -float(np.linalg.solve(np.asarray(A, np.float64), np.asarray(cotangent, np.float64))
                   @ (np.asarray(A, np.float64) @ np.asarray(x, np.float64)))
    assert np.isfinite(float(g)) and float(g) == pytest.approx(exact, rel=1e-4)
    _, info = cg.solve(lambda v: A @ v, 1e-30 * b, lambda r: r, rtol=1e-6)
    assert int(info.iterations) > 0 and bool(info.converged)


def test_vmap_over_parameters_is_the_runs_one_by_one():
    scene = _column()
    c0 = jnp.asarray([12.0, 18.0])

    def p1(c):
        return jaxfsi.rollout(scene, scene.params.replace(c0=c), 10)[1].observers["p1"]

    batched = jax.jit(jax.vmap(p1))(c0)
    for k in range(2):
        np.testing.assert_allclose(np.asarray(batched[k]), np.asarray(jax.jit(p1)(c0[k])), rtol=1e-10,
                                   atol=1e-8)
