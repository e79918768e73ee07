"""The paper's hydrostatic tank with rigid walls (paper 5.1): bottom
pressure against rho g d, the fluid at rest at 1.1 s, no particle crossing a wall; for
both wall models. A module of its own, so that it runs beside the dam break."""

import math

import numpy as np
import pytest

import jaxfsi


def _inside(x, lower, upper):
    return np.all((x >= np.asarray(lower)) & (x <= np.asarray(upper)), axis=1)


VIRTUAL_BIAS = pytest.mark.xfail(
    strict=True, reason="single-layer virtual particles read the bottom pressure 2.4 % low and "
    "ring longer (r.m.s. speed 0.025 m/s at 1.1 s; docs/validation.md); dummy walls meet both")


@pytest.fixture(scope="module", params=["dummy", "virtual"])
def tank(request):
    scene = jaxfsi.scenes.hydrostatic_tank(walls="rigid", wall_model=request.param)
    return request.param, scene, jaxfsi.simulate(scene, progress=False)


def test_tank_no_particle_crosses_a_wall(tank):
    _, _, result = tank
    for _, x, _, active in result.frames:
        assert np.all(active)
        assert np.all(_inside(x, (0.0, 0.0), (0.5, 0.5)))
    assert result.summary["metrics"]["wall_crossings"] == 0
    assert sum(result.summary["excluded"].values()) == 0


def test_tank_bottom_pressure_and_rest(tank, request):
    model, _, result = tank
    if model == "virtual":
        request.applymarker(VIRTUAL_BIAS)
    m = result.summary["metrics"]
    assert m["bottom_pressure_ref_pa"] == pytest.approx(1000 * 9.8 * 0.48)
    assert m["bottom_pressure_rel_error"] < 0.01
    assert m["rms_speed_m_s"] < 0.01 * math.sqrt(9.8 * 0.48)
