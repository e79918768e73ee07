"""What passes between the fluid and the solid each step (:mod:`jaxfsi.coupling.exchange`): a
step with the water's impedance taken implicitly solves its equation; load relaxation lets
the elastic gate run against a stiff fluid, where the staggered gate runs away."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import block, clamped_block

import jaxfsi
from jaxfsi import coupling
from jaxfsi.nmm import elastic
from jaxfsi.nmm import step as nmm_step


def test_a_step_with_the_impedance_solves_its_equation():
    # M a1 + K u1 = f - Z (v1 - v0), Newmark's relations: built once (the coupled run's
    # prebuilt system) or in the step, one Newton iteration meets it (linear elasticity)
    body, model = block()
    scene = clamped_block(body, model)
    solid, params = scene.solid, scene.params
    iface = coupling.interface(body, [np.array([[0.0, 0.0], [1.0, 0.0]])], 0.05)
    ne = solid.elements.shape[0]
    Z = jax.jit(lambda: coupling.impedance(model, iface, 1000.0, 50.0, iface.size, ne))()
    dt = 1e-4
    state = jax.jit(nmm_step.initial_state)(solid, params, dt)
    v0 = solid.free * jnp.zeros_like(state.motion.v).at[:, 1].set(-0.3)  # moving down, supports at rest
    state = state._replace(motion=state.motion._replace(v=v0))
    push = jnp.zeros_like(state.motion.u).at[:, 1].set(-1e4)
    M = elastic.element_matrices(model, params, solid.quadrature, state.motion.u, ne, 0.0, 1.0)
    K = elastic.element_matrices(model, params, solid.quadrature, state.motion.u, ne, 1.0, 0.0)
    step = jax.jit(lambda constants: nmm_step.step(solid, params, constants, state, dt, dt, extra_force=push,
                                                   impedance=Z)[0])  # compiled: op by op takes 30 s
    built = jax.jit(nmm_step.init)(solid, params, dt, impedance=Z)
    for constants in (built, nmm_step.Constants(None, built.loads)):
        new = step(constants)
        s0, s1 = state.motion, new.motion
        f = nmm_step.external_force(solid, params, dt) + push
        r = (elastic.apply_elements(M, solid.elements, s1.a) + elastic.apply_elements(K, solid.elements, s1.u)
             - f + elastic.apply_elements(Z, solid.elements, s1.v - s0.v))
        damped = elastic.apply_elements(Z, solid.elements, s1.v - s0.v)
        assert float(jnp.max(jnp.abs(damped * solid.free))) > 1e-3 * float(jnp.max(jnp.abs(push)))
        assert float(jnp.max(jnp.abs(r * solid.free))) < 1e-8 * float(jnp.max(jnp.abs(push)))


@pytest.mark.filterwarnings("ignore:the solid is .* thick")
def test_load_relaxation_lets_the_gate_run_against_a_stiff_fluid():
    # At c0 = 20 sqrt(g h) the staggered gate runs away within ~30 steps: the load it gets
    # alternates step to step with a growing amplitude (a period-2 mode of the one-step
    # lag). Relaxing it, u_n = w f_n + (1 - w) u_(n-1), damps that mode (gain w / (2 - w)):
    # at w = 0.5 the run goes on, no particle in the gate, the solid's energy within the work.
    c0 = 20 * math.sqrt(9.81 * 0.14)
    plain = jaxfsi.scenes.elastic_gate(dx=0.005, c0=c0, t_end=0.003)
    with pytest.raises(jaxfsi.SimulationError, match="runaway solid|non-finite displacement of the solid"):
        jaxfsi.simulate(plain, progress=False)
    relaxed = jaxfsi.scenes.elastic_gate(dx=0.005, c0=c0, t_end=0.005, load_relaxation=0.5)
    s = jaxfsi.simulate(relaxed, progress=False).summary
    m = s["metrics"]
    assert s["cg_converged"] and m["solid_intrusions"] == 0 and sum(s["excluded"].values()) == 0
    assert m["solid_energy_excess_over_work_rel"] <= 0.0 and m["gate_tip_ux_max_m"] > 0
