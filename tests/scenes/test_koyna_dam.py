"""The Koyna dam's section under its weight and 100 m of water: the loads
balance, and the hydrostatic load alone leaves the neck in compression, far below the
concrete's 3 MPa tensile strength (beam theory at the 66.5 m section: -0.12 MPa at the
upstream face), so the fracture scene must drive the crack by an overload."""

import jax
import numpy as np
import pytest

import jaxfsi
from jaxfsi.nmm import crack, elastic
from jaxfsi.nmm import step as nmm_step
from jaxfsi.scenes.koyna_dam import CONCRETE, NECK, VERTICES, koyna_dam_static


def _area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def test_hydrostatic_load_leaves_the_neck_in_compression():
    scene = koyna_dam_static(2.0)
    p = scene.params
    f = np.asarray(nmm_step.external_force(scene.solid, p))  # constant covers: the resultant per axis
    thrust = 1000.0 * 9.81 * 100.0 ** 2 / 2
    weight = CONCRETE["rho"] * 9.81 * _area(VERTICES)
    assert f[:, 0].sum() == pytest.approx(thrust, rel=1e-12)
    assert f[:, 1].sum() == pytest.approx(-weight, rel=1e-12)
    state, record = jax.jit(nmm_step.static)(scene.solid, p)
    assert bool(record.info.converged)
    solid = scene.solid
    Q = solid.quadrature
    stress = elastic.stress(solid.structure.model, p, Q, state.motion.u)
    s1 = np.asarray(crack.principal(stress)[0])
    nodes = solid.cover.mesh.nodes[solid.cover.patch_node][np.asarray(Q.patches[:, 0])]
    x = np.asarray(Q.rel[:, 0, :]) + nodes
    tip = np.array([scene.get("mesh_size"), NECK])
    near = (np.linalg.norm(x - tip, axis=1) < 5.0) & (np.asarray(Q.weight) > 0)
    assert near.sum() > 20
    assert float(s1[near].max()) < 0.0  # measured -0.076 MPa: compression, t0 = 3 MPa


def test_the_overloaded_dam_cracks_across_its_neck_toward_the_foundation():
    """The fracture scene (a 3 m cover, dt 0.02 s, the water's pressure ramped at 1/s from the
    static equilibrium): the crack grows from the initial crack's tip, runs most of the way
    across the 19.25 m neck and descends toward the foundation (the paper's Fig. 17), all in
    tension, with no NaN and no recompilation; the summary's crack keys are the contract's."""
    from jaxfsi.scenes.koyna_dam import koyna_dam

    scene = koyna_dam(3.0, dt=0.02, t_end=7.0, reservoir="hydrostatic")
    result = jaxfsi.simulate(scene, progress=False)
    m, series = result.summary["metrics"], result.summary["series"]
    assert result.summary["finite"] and m["n_recompiles"] == 0
    tip0 = np.asarray(scene.solid.fracture.cracks.tip[0])
    x, y = np.asarray(series["crack"]["x"]), np.asarray(series["crack"]["y"])
    assert np.allclose([x[1], y[1]], tip0)  # grown from the initial tip (path: mouth, tip, ...)
    # most of the way to the downstream face at the end's height: measured 20.7 m of 23.2
    face = np.interp(m["crack_end_y_m"], [0.0, NECK], [VERTICES[1, 0], VERTICES[2, 0]])
    assert m["crack_end_x_m"] >= 0.8 * face
    assert m["crack_end_y_m"] <= NECK - 3.0  # descending: measured 61.4 m
    assert np.all(np.diff(y[1:]) <= 1e-9)  # never climbing
    assert m["tension_fraction"] >= 0.8  # measured 1.0
    assert 1.0 < m["load_factor_first_growth"] < 10.0  # measured 6.42
    assert m["crack_length_m"] == pytest.approx(series["crack_length"]["length_m"][-1])
    n = result.summary["n_steps"]
    assert len(series["crack_length"]["t"]) == len(series["crack_length"]["opening_m"]) == n
    assert np.all(np.isfinite(series["crack_length"]["opening_m"]))
    # the closed notch's faces (measured 3.4e-6 of an element)
    assert m["crack_penetration_max_m"] < 1e-3 * scene.get("mesh_size")


def test_a_strong_ground_motion_cracks_the_dam_from_its_initial_crack():
    """0.5 g at 3 Hz (near the section's first frequency) with the hydrostatic water and no
    overload: the crack starts from the initial crack within the first second and runs
    across the neck and down, in tension, its faces in contact as the shaking closes them
    (measured: first growth at 0.27 s, 23 events, the end at (24.0, 56.2) m, the downstream
    face there at 27.1 m; without contact: 18 events to (19.3, 56.2) m; the summary states
    the load)."""
    from jaxfsi.scenes.koyna_dam import koyna_dam

    scene = koyna_dam(3.0, load_ramp=0.0, ground_amplitude=0.5 * 9.81, ground_frequency=3.0, t_end=1.0,
                      reservoir="hydrostatic",
                      dt=0.005)
    result = jaxfsi.simulate(scene, progress=False)
    m = result.summary["metrics"]
    assert result.summary["finite"] and m["n_recompiles"] == 0
    assert 0.0 < m["time_first_growth_s"] < 1.0 and m["growth_events"] >= 5
    face = np.interp(m["crack_end_y_m"], [0.0, NECK], [VERTICES[1, 0], VERTICES[2, 0]])
    assert m["crack_end_x_m"] >= 0.6 * face and m["crack_end_y_m"] < NECK - 5.0
    assert m["tension_fraction"] >= 0.8
    assert m["crack_penetration_max_m"] < 1e-3 * scene.get("mesh_size")  # measured 5.9e-6
    assert m["ground_acceleration_m_s2"] == pytest.approx(4.905) and "ground acceleration" in m["load"]


def test_the_dam_beside_an_sph_reservoir_cracks_across_its_neck(tmp_path):
    """The coupled scene: 100 m of SPH water every 3 m behind the dam (3 m cover,
    2/s mass-proportional damping) loads the upstream face through virtual particles; at
    t = 0 that load is the hydrostatic rho g H^2 / 2 (measured 0.998 of it); its gravity
    ramped at 4/s, the crack grows from the initial crack's tip across the neck and down,
    in tension, with no NaN, no recompilation and no particle in the dam (measured: first
    growth at a load factor of 2.6 — the reservoir's acoustic oscillation, +-30 % of the
    face load, and the dam's response make it earlier than the hydrostatic scene's
    quasi-static 6.4 —, 15 events to (19.9, 61.2) m). The figures of the CLI are drawn."""
    from jaxfsi import plot, simulate
    from jaxfsi.scenes.koyna_dam import koyna_dam

    scene = koyna_dam(3.0, dx=3.0, load_ramp=4.0, t_end=1.5, damping=2.0)
    result = simulate(scene, progress=False)
    m, series = result.summary["metrics"], result.summary["series"]
    hydrostatic = 0.5 * 1000.0 * 9.81 * scene.get("water") ** 2
    assert result.records["interface_load"][0, 0] == pytest.approx(hydrostatic, rel=0.01)
    assert result.summary["finite"] and m["n_recompiles"] == 0 and m["solid_intrusions"] == 0
    tip0 = np.asarray(scene.solid.fracture.cracks.tip[0])
    x, y = np.asarray(series["crack"]["x"]), np.asarray(series["crack"]["y"])
    assert np.allclose([x[1], y[1]], tip0)
    face = np.interp(m["crack_end_y_m"], [0.0, NECK], [VERTICES[1, 0], VERTICES[2, 0]])
    assert m["crack_end_x_m"] >= 0.8 * face and m["crack_end_y_m"] <= NECK - 3.0
    assert np.all(np.diff(y[1:]) <= 1e-9) and m["tension_fraction"] >= 0.8
    assert 1.0 < m["load_factor_first_growth"] and "SPH reservoir" in m["load"]
    assert m["crack_penetration_max_m"] < 1e-3 * scene.get("mesh_size")
    assert len(result.crack_frames) == len(result.frames)
    written = plot.write_figures(scene, result, tmp_path)
    assert written[:3] == ["snapshots.png", "crack.png", "crack_length.png"]
    from jaxfsi.options import SPHOptions
    from jaxfsi.scene import make_scene, rectangle
    from jaxfsi.sph.walls import VirtualParticles

    with pytest.raises(ValueError, match="a hydrostatic wall model.s added mass .* is built on the uncut"):
        make_scene("bad", dx=3.0, fluid=[rectangle(-30.0, 0.0, -3.0, 30.0)], lower=(-40.0, -10.0),
                   upper=(10.0, 120.0), v_ref=40.0, t_end=0.1, solid=koyna_dam(3.0, reservoir="hydrostatic"),
                   wetted=[np.array([[0.0, 0.0], [0.0, 103.0]])],
                   sph=SPHOptions(wall_model=VirtualParticles()))
