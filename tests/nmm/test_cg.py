"""Preconditioned conjugate gradients (:mod:`jaxfsi.nmm.cg`): against a dense solve, zero and
tiny right-hand sides; differentiated implicitly: a static solve's gradient against finite
differences, finite at a zero load and for a tiny cotangent in float32."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, stiffness

import jaxfsi
from jaxfsi.nmm import cg
from jaxfsi.nmm import step as nmm_step
from jaxfsi.scenes.cantilever import cantilever


def test_cg_agrees_with_a_dense_solve():
    scene = cantilever(mesh_size=0.05, order=0, rtol=1e-11)
    state, record = jax.jit(nmm_step.static)(scene.solid, scene.params)
    K = stiffness(scene)
    f = np.asarray(nmm_step.external_force(scene.solid, scene.params)).reshape(-1)
    free = np.asarray(scene.solid.free).reshape(-1) > 0
    u = np.zeros_like(f)
    u[free] = np.linalg.solve(K[np.ix_(free, free)], f[free])
    got = np.asarray(state.motion.u).reshape(-1)
    assert np.linalg.norm(got - u) <= 1e-8 * np.linalg.norm(u)
    assert bool(record.info.converged) and float(record.info.cg_residual) <= 1e-10


def test_cg_zero_and_tiny_right_hand_sides():
    def matvec(v):
        return 2.0 * v

    for dtype in (jnp.float32, jnp.float64):
        for scale in (0.0, 1e-30):
            b = jnp.full((5, 2), scale, dtype)
            x, info = cg.solve(matvec, b, lambda r: r, rtol=1e-6)
            assert np.all(np.isfinite(np.asarray(x)))
            np.testing.assert_allclose(np.asarray(x), np.asarray(b) / 2, rtol=1e-5)
            assert bool(info.converged)


def _tip(scene, params):
    _, record = nmm_step.static(scene.solid, params)
    return record.probes[0, 1]


def test_gradient_of_a_static_solve_is_implicit_and_matches_finite_differences():
    scene = cantilever(mesh_size=0.05, order=0, rtol=1e-13)
    p = scene.params

    def tip_of(E_value, nu_value):
        q = eqx.tree_at(lambda m: (m.E, m.nu), p, (jnp.atleast_1d(E_value), jnp.atleast_1d(nu_value)))
        return _tip(scene, q)

    E0, nu0 = float(p.E[0]), float(p.nu[0])
    dE, dnu = jax.jit(jax.grad(tip_of, argnums=(0, 1)))(E0, nu0)
    tip = float(tip_of(E0, nu0))
    assert float(dE) == pytest.approx(-tip / E0, rel=1e-9)  # u scales exactly as 1/E
    h = 1e-4
    fd = central_difference(lambda nu: tip_of(E0, nu), nu0, h)
    assert float(dnu) == pytest.approx(fd, rel=1e-6)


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
