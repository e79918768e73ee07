"""The paper's dam break in elastic NMM walls (:func:`jaxfsi.scenes.dam_break_elastic`) runs
through impact and run-up stably (a module of its own, so the suite's workers start it
early; the rigid walls' dam break against Buchner: ``test_validation.py``)."""

import jaxfsi


def test_dam_break_in_elastic_walls_runs_through_impact_and_run_up_stably():
    # the paper's dam break (5.2) in 0.1 m concrete NMM walls, H/25, to t sqrt(g/H) = 5: the
    # impact, the run-up and its fall (the scene's t* = 7.5 at H/25 and H/50: see the README)
    scene = jaxfsi.scenes.dam_break_elastic(dx=0.6 / 25, t_end=5 * (0.6 / 9.81) ** 0.5)
    s = jaxfsi.simulate(scene, progress=False).summary  # raises on a NaN
    m = s["metrics"]
    assert s["finite"] and s["cg_converged"]
    assert m["solid_intrusions"] == 0 and m["wall_crossings"] == 0
    assert m["solid_energy_excess_over_work_rel"] <= 0.0  # the walls never gain more than the work
    assert m["interface_work_j"] > 0 and m["interface_force_imbalance_rel"] < 1e-12
    assert abs(m["p1_rise_tstar"] - m["p1_rise_tstar_ref"]) <= 0.25  # Buchner's impact time
    assert m["wall_top_ux_max_m"] > 0 and m["wall_root_sigma_yy_min_pa"] < 0
    assert 0.5 < m["impact_height_m"] < 1.8  # the jet climbs the right wall, stays in the tank
    assert {"t_s", "ux_m", "uy_m"} <= set(s["series"]["wall_displacement"])
