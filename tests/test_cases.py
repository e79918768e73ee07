"""The built-in calibration cases (:mod:`jaxfsi.cases`): a measured record is matched at its
own times."""

from jaxfsi import cases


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
