"""The oscillating plate (:mod:`jaxfsi.scenes.oscillating_plate`): its period against Gray,
Monaghan & Swift's linear theory."""

import pytest

import jaxfsi
from jaxfsi.scenes.oscillating_plate import oscillating_plate


def test_oscillating_plate_period_of_gray_monaghan_swift():
    m = jaxfsi.simulate(oscillating_plate(periods=2, steps_per_period=30)).summary["metrics"]
    assert m["period_ref_s"] == pytest.approx(0.254, abs=1e-3)
    assert m["period_rel_error"] < 0.03
