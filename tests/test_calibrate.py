"""Calibration by gradient descent (:mod:`jaxfsi.calibrate`): the cantilever's E recovered
from half the true value; an optax optimizer on the same compiled loss; forward mode's
gradient the reverse one's; a run that blows up an infinite loss, not a huge finite one.
The command line's contract is ``test_cli.py``'s; the coupled plate's calibration is in
notebooks/calibrate_plate.ipynb (executed by test_notebooks.py)."""

import pytest

from jaxfsi import cases


def test_cantilever_modulus_recovered_from_half_the_true_value():
    result = cases.run("cantilever", 0.5)
    assert result["initial"] == pytest.approx(0.5 * result["true"])
    assert result["rel_error"] < 0.01
    assert 0 < result["iterations"] <= 30 and result["stopped_by"] in ("loss_tol", "step_tol")
    assert result["history"][-1]["loss"] < 1e-3 * result["history"][0]["loss"]


def test_an_optax_optimizer_drives_the_same_compiled_loss():
    import optax

    from jaxfsi.calibrate import calibrate

    case, scene, _, truth, _, _, loss = cases.problem("cantilever")
    fit = calibrate(loss, scene.params, "E", start={"E": 0.5 * truth}, optimizer=optax.adam(0.05),
                    max_iterations=15)
    losses = [h["loss"] for h in fit.history]
    assert losses[-1] < 0.1 * losses[0]
    assert abs(fit.final["E"] - truth) < abs(fit.initial["E"] - truth)


def test_a_run_that_blows_up_is_an_infinite_loss_not_a_huge_finite_one():
    """A coupled run flung apart (the plate at E = 1 Pa) flags its status; the loss is +inf
    there, so a calibration starting from it stops with an error naming the values."""
    import jax
    import numpy as np

    from jaxfsi import params, scenes
    from jaxfsi.calibrate import calibrate, record_loss

    plate = scenes.hydrostatic_plate(dx=0.1, water=1.0, kernel="wendland")

    def midspan(final, records):
        return records.solid.probes[:, 0, 1]

    loss = record_loss(plate, 40, midspan, np.full(40, -4e-5))
    assert np.isfinite(float(jax.jit(loss)(plate.params)))
    soft = params.replace(plate.params, "solid.E", 1.0)
    assert float(jax.jit(loss)(soft)) == np.inf
    with pytest.raises(FloatingPointError, match="solid.E"):
        # forward mode: the cheaper compile (one tangent sweep); the start's check is the same
        calibrate(loss, plate.params, "solid.E", start={"solid.E": 1.0}, mode="forward")


def test_forward_mode_gradient_is_the_reverse_one():
    """mode="forward" (one jvp sweep a parameter, no backward pass) gives value-and-grad's
    loss and gradient in E and rho_s to round-off."""
    import jax.numpy as jnp
    import numpy as np

    from jaxfsi.calibrate import calibrate, value_and_grad_fn

    case, scene, _, truth, _, _, loss = cases.problem("cantilever")
    theta = jnp.log(jnp.asarray([0.7 * truth, 1.3 * float(scene.params.rho[0])]))
    fns = (value_and_grad_fn(loss, ("E", "rho"), (jnp.exp, jnp.exp), mode) for mode in ("reverse", "forward"))
    (v_r, g_r), (v_f, g_f) = (fn(theta, scene.params) for fn in fns)
    assert float(v_f) == pytest.approx(float(v_r), rel=1e-12)
    assert np.all(np.abs(np.asarray(g_r)) > 0)
    np.testing.assert_allclose(np.asarray(g_f), np.asarray(g_r), rtol=1e-9)
    with pytest.raises(ValueError, match="mode"):
        calibrate(loss, scene.params, "E", mode="sideways")
