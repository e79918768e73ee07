"""The paper's hydrostatic tank (5.1, :mod:`jaxfsi.scenes.hydrostatic_tank`) with concrete
NMM walls carries the hydrostatic load, its momentum balanced (the rigid walls' tank:
``test_validation_tank.py``)."""

import pytest

import jaxfsi


@pytest.fixture(scope="module")
def tank():
    """The paper's tank (5.1) with concrete NMM walls (dummy particles moving with them,
    reaction loads): dx 0.02 m, dt 1e-4 s, 1.1 s."""
    return jaxfsi.simulate(jaxfsi.scenes.hydrostatic_tank(), progress=False).summary


def test_tank_with_nmm_walls_carries_the_hydrostatic_load(tank):
    m = tank["metrics"]
    assert tank["finite"] and tank["cg_converged"] and m["wall_crossings"] == 0
    assert m["bottom_point_load_ref_n"] == pytest.approx(94.08)
    assert m["bottom_point_load_rel_error"] < 0.007 and m["bottom_point_load_max_rel_error"] < 0.007
    assert m["bottom_pressure_ref_pa"] == pytest.approx(4704.0)
    assert m["bottom_load_pressure_rel_error"] < 0.007  # the traction on the bottom
    assert m["interface_force_imbalance_rel"] < 1e-12  # reaction loads: momentum balances


@pytest.mark.xfail(strict=True, reason="eq. 9's reading at the bottom of the NMM tank is 1.8 % low "
                   "(the load it carries within 0.7 %); the rigid tank's dummy walls read within 1 %")
def test_tank_with_nmm_walls_reads_the_hydrostatic_pressure_at_its_bottom(tank):
    assert tank["metrics"]["bottom_pressure_rel_error"] < 0.01  # the rigid tank's bound
