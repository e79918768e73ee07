"""A water column on a clamped plate (:mod:`jaxfsi.scenes.hydrostatic_plate`): its deflection
against plate theory and the solid alone under the same load; stepped with neutral
(average-acceleration) Newmark the staggered plate is unstable."""

import pytest

import jaxfsi


def test_plate_under_a_water_column_deflects_as_plate_theory_and_as_the_solid_alone():
    # the plate (1 m x 0.05 m aluminium, 2 m of water), dx 0.1 m, to 0.5 s
    scene = jaxfsi.scenes.hydrostatic_plate(dx=0.1)
    s = jaxfsi.simulate(scene, progress=False).summary
    m = s["metrics"]
    D = 67.5e9 * 0.05**3 / (12 * (1 - 0.3**2))
    assert m["midspan_deflection_ref_m"] == pytest.approx(9.81 * (1000 * 2.0 + 2700 * 0.05) / (384 * D))
    assert m["midspan_deflection_rel_error"] < 0.05  # thin-plate theory (shear adds ~3 % here)
    # the coupling passes the water's weight exactly: the same as the NMM plate under
    # rho g H as a pressure (measured 0.6 % apart at this fluid resolution, 0.05 % at dx 0.05)
    assert m["midspan_deflection_m"] == pytest.approx(m["midspan_deflection_solid_alone_m"], rel=0.01)
    assert m["midspan_ringing_m"] < 0.1 * m["midspan_deflection_m"]  # rings down, does not grow
    assert m["interface_force_imbalance_rel"] < 1e-12 and s["cg_converged"]


@pytest.mark.filterwarnings("ignore:.*fluid particles were excluded")
def test_average_acceleration_plate_under_water_is_unstable_staggered():
    # the one-step lag of the fluid's load feeds the plate's high modes when the solid's
    # scheme is neutral: why the coupled scenes step the solid with dissipative Newmark
    # (it grows without bound: by 0.13 s it has squeezed 40 % of the water out of its density
    # bounds, which stops the run, before it is flung out of the domain at 0.14 s)
    scene = jaxfsi.scenes.hydrostatic_plate(dx=0.1, newmark_gamma=0.5, t_end=0.3)
    with pytest.raises(jaxfsi.SimulationError,
                       match="runaway solid|non-finite displacement of the solid|of the fluid excluded"):
        jaxfsi.simulate(scene, progress=False)
