"""Implicit NMM dynamics (:mod:`jaxfsi.nmm.dynamics`): Shi's static mode marches to the static
solution; the element matrices' forces are the quadrature's; CG's first guesses (a
recycled basis, a dense inverse) change the cost, not the answer nor its gradient;
mass-proportional damping decays at half its rate and balances the energy."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, point_loaded

import jaxfsi
from jaxfsi.nmm import dynamics, elastic
from jaxfsi.nmm import step as nmm_step
from jaxfsi.scenes.cantilever import cantilever, euler_bernoulli_period


def test_shi_static_mode_marches_to_the_static_solution():
    base = cantilever(mesh_size=0.05, order=0)
    static = point_loaded(base)
    _, reference = jax.jit(nmm_step.static)(static.solid, static.params)
    scheme = dynamics.Newmark(0.5, 1.0, velocity_factor=0.0)  # Shi's DDA, velocities reset
    dda = point_loaded(base, scheme=scheme, dt=0.1, t_end=2.0)
    state, records = jax.jit(lambda s, p: jaxfsi.rollout(s, p, 20, chunk=5))(dda, dda.params)
    tips = np.asarray(records.solid.probes[:, 0, 1])
    assert np.all(np.diff(np.abs(tips)) >= -1e-18)  # monotone approach, no overshoot
    assert tips[-1] == pytest.approx(float(reference.probes[0, 1]), rel=1e-6)


@pytest.mark.parametrize("order", [0, 1])
def test_element_matrix_forces_equal_the_quadrature_forces(order):
    import dataclasses

    scene = cantilever(mesh_size=0.05, order=order)
    m = dataclasses.replace(scene.solid.structure.model, damping=True)
    p, Q = scene.params.replace(damping=3.0), scene.solid.quadrature
    D = dataclasses.replace(scene.solid.discretisation, model=m)
    u, v = jax.random.normal(jax.random.key(0), (2,) + scene.solid.u0.shape) * 1e-4
    f = nmm_step.external_force(scene.solid, p)

    @jax.jit
    def both(u, v):
        S = dynamics.system(D, p, scene.solid.u0, dynamics.Inertia(1e6), keep_parts=True)
        f_int, m_times, c_times = dynamics.forces(D, p, None, S)
        state = dynamics.Motion(u, v, jnp.zeros_like(u))
        return ((f_int(u), m_times(v), c_times(v), dynamics.energy(D, p, state, f, None, S)),
                (elastic.internal_force(m, p, Q, u), elastic.mass_times(m, p, Q, v),
                 3.0 * elastic.mass_times(m, p, Q, v), dynamics.energy(D, p, state, f)))

    by_matrices, by_quadrature = both(u, v)
    for a, b in zip(by_matrices, by_quadrature):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * float(jnp.abs(b).max()))


def _guessing(scene, recycle, dense_max_dofs=0):
    import dataclasses

    S = scene.solid.structure
    options = dataclasses.replace(S.options, recycle=recycle, dense_max_dofs=dense_max_dofs)
    solid = dataclasses.replace(scene.solid, structure=dataclasses.replace(S, options=options))
    return dataclasses.replace(scene, solid=solid)


def _final_tip(scene):
    def run(E_value):
        params = eqx.tree_at(lambda m: m.E, scene.params, jnp.atleast_1d(E_value))
        _, rec = jaxfsi.rollout(scene, params, 50, chunk=10)
        return rec.solid.probes[-1, 0, 1], rec.solid

    return run


@pytest.mark.parametrize("guess", ["recycled", "dense inverse"])
def test_guesses_change_the_cost_not_the_answer_nor_its_gradient(guess):
    """A recycled basis or the dense inverse of a small linear system (one product a step)
    as CG's first guess: the same run and gradient as plain CG, for fewer iterations."""
    base = cantilever(mesh_size=0.05, order=0, dynamic=True, steps_per_period=25)
    E0 = float(base.params.E[0])
    guessed = _guessing(base, 8) if guess == "recycled" else _guessing(base, 0, dense_max_dofs=10**4)
    runs = [jax.jit(jax.value_and_grad(_final_tip(scene), has_aux=True))(E0)
            for scene in (_guessing(base, 0), guessed)]
    (_, plain), g_plain = runs[0]
    (_, fast), g_fast = runs[1]
    assert bool(np.all(fast.info.converged)) and bool(np.all(plain.info.converged))
    np.testing.assert_allclose(np.asarray(fast.probes), np.asarray(plain.probes), rtol=1e-7,
                               atol=1e-7 * float(np.abs(plain.probes).max()))
    assert float(g_fast) == pytest.approx(float(g_plain), rel=1e-6)
    assert int(np.sum(fast.info.cg_iterations)) < 0.9 * int(np.sum(plain.info.cg_iterations))
    tip = jax.jit(lambda E_value: _final_tip(guessed)(E_value)[0])
    h = 1e-4 * E0
    fd = central_difference(tip, E0, h)
    assert float(g_fast) == pytest.approx(fd, rel=1e-4)


def test_mass_proportional_damping_decays_at_half_its_rate_and_balances_the_energy():
    """C = a M damps every mode as exp(-a t / 2): the damped beam's swing over the undamped
    one's at each of three troughs, against that envelope (to 1 %: average acceleration
    errs by (omega dt)^2 / 4 = 0.4 % at 50 steps a period); and average acceleration's
    discrete balance E_n = E_0 - sum du . C (v0 + v1) / 2, to round-off."""
    period = euler_bernoulli_period(1.0, 0.1, 2.0e11, 7850.0)
    rate = 0.05 * 2 * np.pi / period  # [1/s]
    runs = {}
    for damping in (None, rate):
        scene = cantilever(mesh_size=0.05, dynamic=True, steps_per_period=50, periods=3, damping=damping)
        p, solid, dt = scene.params, scene.solid, jnp.asarray(scene.dt)
        constants = jax.jit(nmm_step.init)(solid, p, dt)
        _, _, c_times = dynamics.forces(solid.discretisation, p, None, constants.system)

        def body(carry, _, solid=solid, p=p, dt=dt, constants=constants, c_times=c_times):
            state, t = carry
            new, rec = nmm_step.step(solid, p, constants, state, t + dt, dt)
            old, now = state.motion, new.motion
            lost = 0.0 if c_times is None else jnp.sum((now.u - old.u) * c_times(0.5 * (old.v + now.v)))
            return (new, t + dt), (rec.probes[0, 1], rec.energy, lost)

        state = jax.jit(nmm_step.initial_state)(solid, p, dt)
        zero = jnp.zeros_like(solid.u0)
        e0 = dynamics.energy(solid.discretisation, p, state.motion, zero)
        run = jax.jit(lambda s, body=body, dt=dt: jax.lax.scan(body, (s, 0 * dt), None, 150)[1])
        runs[damping] = (e0, *run(state))
    _, free_tip, _, _ = runs[None]
    e0, tip, energy, lost = runs[rate]
    t = period / 50 * np.arange(1, 151)
    for k in (1, 2, 3):  # the troughs near t = k T
        window = slice(50 * k - 12, 50 * k + 12)
        ratio = np.min(np.asarray(tip)[window]) / np.min(np.asarray(free_tip)[window])
        t_k = t[window][np.argmin(np.asarray(tip)[window])]
        assert ratio == pytest.approx(np.exp(-0.5 * rate * t_k), rel=0.01)
    balance = np.asarray(energy) + np.cumsum(np.asarray(lost))
    assert float(energy[-1]) < 0.5 * float(e0)
    np.testing.assert_allclose(balance, float(e0), rtol=1e-8)
