"""Gradients of a whole run with respect to Params against float64 central differences,
and one compiled step per scene structure."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfsi


def _column():
    params = jaxfsi.Params(c0=15.0, alpha=0.05, gravity=(0.0, -9.81))
    tank = np.array([[0.0, 0.6], [0.0, 0.0], [0.5, 0.0], [0.5, 0.6]])
    return jaxfsi.make_scene(
        "column", dx=0.025, fluid=[jaxfsi.rectangle(0.0, 0.0, 0.2, 0.3)], walls=[tank],
        lower=(-0.1, -0.1), upper=(0.6, 0.7), params=params, v_ref=2.0, t_end=0.05,
        initial_pressure=lambda x: 0.0 * x[:, 0], delta_sph=True, shepard_every=10,
        observers=[("probe", jaxfsi.PressureProbe(((0.0, 0.05),)))],
    )


@pytest.mark.parametrize("name", ["c0", "alpha", "rho0"])
def test_gradient_of_a_run_matches_central_differences(name):
    scene = _column()

    def loss(value):
        params = eqx_replace(scene.params, name, value)
        final, records = jaxfsi.rollout(scene, params, 60, chunk=10)
        return jnp.mean(final.fluid.x[:, 0]) + 1e-4 * jnp.mean(records["probe"])

    x0 = float(getattr(scene.params, name))
    grad = float(jax.grad(loss)(jnp.asarray(x0)))
    eps = 1e-4 * x0
    fd = (float(loss(jnp.asarray(x0 + eps))) - float(loss(jnp.asarray(x0 - eps)))) / (2 * eps)
    assert np.isfinite(grad)
    assert grad == pytest.approx(fd, rel=2e-3, abs=1e-9)
    assert abs(fd) > 1e-8  # the run does depend on the parameter


def eqx_replace(params, name, value):
    return eqx.tree_at(lambda p: getattr(p, name), params, value)


def test_new_parameters_reuse_the_compiled_step():
    scene = jaxfsi.scenes.hydrostatic_tank(dx=0.05, depth=0.3, walls="rigid")
    first = jaxfsi.simulate(scene, n_steps=20, progress=False)
    params = scene.params.replace(alpha=0.2)
    second = jaxfsi.simulate(scene, n_steps=20, params=params, progress=False)
    assert first.summary["compile_s"] > 0
    assert second.summary["compile_s"] == 0.0
    assert not np.allclose(np.asarray(first.final.fluid.v), np.asarray(second.final.fluid.v))
