"""Mass exactly and momentum to round-off, in float64, wall-free and without gravity."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfsi
from jaxfsi import rollout


def _blob(integrator, delta_sph, shepard_every):
    params = jaxfsi.Params(c0=10.0, alpha=0.05, nu=1e-4, gravity=(0.0, 0.0))
    scene = jaxfsi.make_scene(
        "blob", dx=0.02, fluid=[jaxfsi.rectangle(0.4, 0.4, 0.6, 0.6)], lower=(0.0, 0.0),
        upper=(1.0, 1.0), params=params, v_ref=1.0, t_end=0.01,
        sph=jaxfsi.SPHOptions(integrator=integrator, delta_sph=delta_sph, shepard_every=shepard_every),
        initial_pressure=lambda x: 50.0 * np.sin(40.0 * x[:, 0]) * np.cos(30.0 * x[:, 1]),
    )
    rng = np.random.default_rng(0)
    v0 = jnp.asarray(0.3 * rng.standard_normal(scene.fluid.v.shape))
    return scene, v0


@pytest.mark.parametrize("integrator", [jaxfsi.Leapfrog(), jaxfsi.Symplectic()],
                         ids=["leapfrog", "symplectic"])
@pytest.mark.parametrize("delta_sph", [False, True], ids=["plain", "delta"])
def test_mass_and_momentum_conserved(integrator, delta_sph):
    scene, v0 = _blob(integrator, delta_sph, shepard_every=7)
    scene = eqx.tree_at(lambda s: s.fluid.v, scene, v0)
    params = scene.params
    state0 = jaxfsi.initial_state(scene, params)
    final, _ = rollout(scene, params, 120, state0, chunk=12)
    assert bool(jnp.all(final.fluid.active))
    m = params.rho0 * scene.fluid.volume
    mass0, mass1 = jnp.sum(m[state0.fluid.active]), jnp.sum(m[final.fluid.active])
    assert float(mass1) == float(mass0)  # exactly: fixed masses, nothing excluded
    p0 = jnp.sum(m[:, None] * state0.fluid.v, axis=0)
    p1 = jnp.sum(m[:, None] * final.fluid.v, axis=0)
    scale = float(jnp.sum(m * jnp.linalg.norm(state0.fluid.v, axis=1)))
    assert np.all(np.abs(np.asarray(p1 - p0)) < 1e-12 * scale)
    # the flow did change: the check is not vacuous
    assert float(jnp.max(jnp.abs(final.fluid.v - state0.fluid.v))) > 1e-2
