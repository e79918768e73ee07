"""Antoci's elastic gate (:mod:`jaxfsi.scenes.elastic_gate`) opens downstream, its energy the
water's work (a module of its own, so the suite's workers start it early)."""

import pytest

import jaxfsi


@pytest.mark.filterwarnings("ignore:the solid is .* thick")  # one spacing thick at this dx
def test_elastic_gate_opens_downstream_and_its_energy_is_the_waters_work():
    # Antoci's gate, coarse (dx 5 mm), its first 15 ms: the free end moves with the water
    scene = jaxfsi.scenes.elastic_gate(dx=0.005, t_end=0.015)
    s = jaxfsi.simulate(scene, progress=False).summary
    m = s["metrics"]
    assert s["cg_converged"] and m["gate_tip_ux_max_m"] > 0
    assert m["solid_energy_excess_over_work_rel"] <= 0.0 and m["interface_work_j"] > 0
    # no particle inside the gate, none thrown out at its free end's corners
    assert m["solid_intrusions"] == 0 and sum(s["excluded"].values()) == 0
    assert {"t", "ux", "uy"} <= set(s["series"]["gate_tip"])
