"""Calibration by gradient descent: the cantilever's E recovered from its tip
record from 0.5x and 2x the true value, through the command line's contract; the coupled
plate's is in notebooks/calibrate_plate.ipynb (executed by test_notebooks.py)."""

import json

import pytest

from jaxfsi import cases, cli


def test_cantilever_modulus_recovered_from_half_the_true_value():
    result = cases.run("cantilever", 0.5)
    assert result["initial"] == pytest.approx(0.5 * result["true"])
    assert result["rel_error"] < 0.01
    assert 0 < result["iterations"] <= 30 and result["stopped_by"] in ("loss_tol", "step_tol")
    assert result["history"][-1]["loss"] < 1e-3 * result["history"][0]["loss"]


def test_cli_calibrate_writes_the_contract_from_twice_the_true_value(tmp_path):
    assert cli.main(["calibrate", "cantilever", "--out", str(tmp_path), "--start-factor", "2"]) == 0
    result = json.loads((tmp_path / "calibration.json").read_text())
    for key in ("case", "parameter", "true", "initial", "final", "rel_error", "iterations", "history"):
        assert key in result
    assert result["case"] == "cantilever" and result["parameter"] == "E"
    assert result["initial"] == pytest.approx(2 * result["true"])
    assert result["rel_error"] < 0.01
    assert (tmp_path / "calibration.png").stat().st_size > 0


def test_unknown_case_and_parameter_are_refused():
    with pytest.raises(SystemExit, match="unknown case"):
        cli.main(["calibrate", "nope", "--out", "/tmp/unused"])
    with pytest.raises(SystemExit, match="start-factor"):
        cli.main(["calibrate", "cantilever", "--start-factor", "-1"])
    from jaxfsi import scenes
    from jaxfsi.calibrate import calibrate

    beam = scenes.cantilever(mesh_size=0.05)
    with pytest.raises(ValueError, match="no 'c0'"):
        calibrate(lambda p: 0.0, beam.params, "c0")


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


def test_a_measured_record_is_matched_at_its_own_times():
    """antoci-gate's loss compares the simulated record, interpolated in time, with the
    measured points inside the fitted window only (no interpolated 'measurement')."""
    from types import SimpleNamespace

    import jax.numpy as jnp
    import numpy as np

    times, values = cases.antoci_record(0.045)
    np.testing.assert_allclose(times, [0.043])
    np.testing.assert_allclose(values, [[0.01318, 0.00092]])
    record_times = np.linspace(0.01, 0.05, 5)
    probes = jnp.stack([jnp.stack([record_times, 2 * record_times], 1)], axis=1)
    records = SimpleNamespace(solid=SimpleNamespace(probes=probes))
    at = cases.at_times(cases.solid_probe, record_times, times)
    np.testing.assert_allclose(np.asarray(at(None, records)), [[0.043, 0.086]], rtol=1e-12)
