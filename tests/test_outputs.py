"""What a run leaves behind: a strict-JSON summary (null, with a reason, for a metric its
window or reference lies past the run's end), the run's end exactly at t_end, frames and
records written chunk by chunk and read back (:func:`jaxfsi.load`), a run stopped by a
guard, by SIGINT or by SIGTERM keeping its summary (``stopped``), frames and records up
to its last chunk, and ``run --from summary.json`` repeating a run."""

import json
import signal
import subprocess
import sys
import time

import equinox as eqx
import numpy as np
import pytest
from helpers import small_tank

import jaxfsi
from jaxfsi import cli


def strict_json(path):
    """The file parsed by a strict JSON parser (NaN and Infinity refused, as JSON.parse does)."""
    def refuse(token):
        raise ValueError(f"{path} is not strict JSON: {token}")
    return json.loads(path.read_text(), parse_constant=refuse)


def test_a_short_dam_break_writes_strict_json_with_null_metrics_outside_their_window(tmp_path):
    scene = jaxfsi.scenes.dam_break(dx=0.05)
    jaxfsi.simulate(scene, t_end=0.05, progress=False, out=tmp_path)
    s = strict_json(tmp_path / "summary.json")
    m, why = s["metrics"], s["unavailable"]
    # t* = 0.2 at the end: Buchner's plateau window (3 <= t* <= 5) and rise (2.6) not reached
    for key in ("p1_mean_3_5_pstar", "p1_mean_3_5_pstar_rel_error", "p1_rise_tstar", "impact_height_m"):
        assert m[key] is None and why[key]
    assert "before its window t* in [3, 5]" in why["p1_mean_3_5_pstar"]
    assert m["p1_rise_tstar_ref"] == pytest.approx(2.619, abs=1e-3)  # the reference itself stays
    assert s["series"]["run_up"]["y_m"][0] is None  # no particle at the wall yet: null, not -Infinity
    run = s["run"]
    assert run["scene"] == "dam-break" and run["options"]["dx"] == 0.05 and run["options"]["H"] == 0.6
    assert run["precision"] == "float64" and run["t_end_s"] == 0.05
    assert {"jaxfsi", "jax", "jaxlib", "numpy", "python"} <= set(run["versions"])


def test_a_short_gate_run_reports_no_error_against_a_peak_it_did_not_reach(tmp_path):
    s = jaxfsi.simulate(jaxfsi.scenes.elastic_gate(dx=0.01), t_end=0.005, progress=False).summary
    assert s["metrics"]["gate_tip_ux_max_m"] > 0  # the run's own peak is a figure of the run
    for key in ("gate_tip_ux_max_rel_error", "gate_tip_ux_rms_error_m", "gate_tip_uy_rms_error_m"):
        assert s["metrics"][key] is None and "before" in s["unavailable"][key]


@pytest.mark.parametrize("t_end", [0.0123, 0.1])
def test_the_run_ends_at_t_end_exactly_in_a_shortened_last_chunk(tmp_path, t_end):
    scene = jaxfsi.scenes.dam_break(dx=0.05)
    result = jaxfsi.simulate(scene, t_end=t_end, progress=False, out=tmp_path)
    s = result.summary
    assert s["t_end_s"] == pytest.approx(t_end, rel=1e-12)
    assert s["dt_s"] <= scene.dt and s["n_steps"] * s["dt_s"] == pytest.approx(t_end, rel=1e-12)
    assert s["n_steps"] == int(np.ceil(t_end / scene.dt))
    run = jaxfsi.load(tmp_path)
    chunks = -(-s["n_steps"] // scene.save_every)
    assert len(run.frames["t"]) == chunks + 1 and run.frames["t"][-1] == pytest.approx(t_end, rel=1e-12)
    assert len(run.records["t"]) == s["n_steps"]


def test_frames_and_records_read_back_as_the_run_made_them(tmp_path):
    scene = jaxfsi.scenes.dam_break(dx=0.05)
    result = jaxfsi.simulate(scene, t_end=0.1, progress=False, out=tmp_path)
    run = jaxfsi.load(tmp_path)
    assert run.summary == json.loads(json.dumps(result.summary))
    n, nf = len(result.frames), scene.n_fluid
    assert run.frames["fluid_x"].shape == (n, nf, 2) and run.frames["fluid_v"].shape == (n, nf, 2)
    for k, (t, x, p, active) in enumerate(result.frames):
        assert run.frames["t"][k] == t
        np.testing.assert_array_equal(run.frames["fluid_x"][k], x)
        np.testing.assert_array_equal(run.frames["fluid_p"][k], p)
        np.testing.assert_array_equal(run.frames["fluid_active"][k], active)
    np.testing.assert_array_equal(run.frames["fluid_rho"][-1], result.final.fluid.rho)
    for name in ("t", "p1", "front"):
        np.testing.assert_array_equal(run.records[name], result.records[name])


def test_a_solid_and_a_cracking_solid_save_their_mesh_fields(tmp_path):
    scene = jaxfsi.scenes.cantilever(mesh_size=0.05, dynamic=True)
    result = jaxfsi.simulate(scene, n_steps=20, progress=False, out=tmp_path / "beam")
    frames = jaxfsi.load(tmp_path / "beam").frames
    n_elements = scene.solid.cover.n_elements
    assert frames["solid_stress"].shape == (len(result.solid_frames), n_elements, 3)
    np.testing.assert_array_equal(frames["solid_u"][-1], result.final.solid.motion.u)
    sxx, syy, sxy = frames["solid_stress"][-1].T
    np.testing.assert_allclose(frames["solid_von_mises"][-1] ** 2, sxx**2 - sxx * syy + syy**2 + 3 * sxy**2)
    frames = jaxfsi.load(_hanging_block_run(tmp_path / "block")).frames
    assert frames["crack_segments"].ndim == 4 and frames["crack_points_x"].shape[-1] == 2
    assert np.any(frames["crack_owner"][-1] >= 0)  # the block's initial crack


def _hanging_block_run(out):
    jaxfsi.simulate(jaxfsi.scenes.hanging_block(), n_steps=20, progress=False, out=out)
    return out


def test_a_guard_stop_keeps_the_summary_frames_and_records_to_the_last_good_chunk(tmp_path):
    scene = small_tank()
    v = scene.fluid.v.at[3, 0].set(float("nan"))
    scene = eqx.tree_at(lambda s: s.fluid.v, scene, v)
    with pytest.raises(jaxfsi.SimulationError, match="non-finite") as err:
        jaxfsi.simulate(scene, n_steps=3 * scene.save_every, progress=False, out=tmp_path)
    s = strict_json(tmp_path / "summary.json")
    assert s["stopped"]["cause"] == "guard" and s["stopped"]["step"] == 1 and s["finite"] is False
    assert "non-finite" in s["stopped"]["message"]
    run = jaxfsi.load(tmp_path)
    assert len(run.frames["t"]) == 1 and run.frames["t"][0] == 0.0  # the blow-up came in the first chunk
    assert err.value.result.summary == s


def test_a_blow_up_after_some_chunks_keeps_them(tmp_path):
    scene = jaxfsi.scenes.dam_break(dx=0.05)
    scene = jaxfsi.scenes.dam_break(dx=0.05, dt=8 * scene.dt_bound, force_dt=True)
    with pytest.raises(jaxfsi.SimulationError) as err:
        jaxfsi.simulate(scene, t_end=1.0, progress=False, out=tmp_path)
    s = strict_json(tmp_path / "summary.json")
    run = jaxfsi.load(tmp_path)
    assert s["stopped"]["cause"] == "guard" and s["n_steps"] == len(run.records["t"])
    done = s["n_steps"] // scene.save_every
    assert done >= 1 and len(run.frames["t"]) == done + 1
    assert s["stopped"]["step"] > s["n_steps"]  # the first failed step, in the chunk not kept
    assert err.value.result.records["t"].shape == (s["n_steps"],)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signalled_run_stops_at_its_chunk_and_keeps_what_it_made(tmp_path, sig, code):
    command = [sys.executable, "-m", "jaxfsi", "run", "dam-break", "--dx", "0.05", "--t-end", "30",
               "--out", str(tmp_path), "--no-progress"]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not (tmp_path / "records" / "00001.npz").exists():
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.2)
    process.send_signal(sig)
    _, err = process.communicate(timeout=300)
    assert process.returncode == code, err
    s = strict_json(tmp_path / "summary.json")
    assert s["stopped"]["cause"] == sig.name and s["stopped"]["t_s"] == pytest.approx(s["t_end_s"])
    run = jaxfsi.load(tmp_path)
    assert len(run.records["t"]) == s["n_steps"] > 0 and len(run.frames["t"]) == len(list(
        (tmp_path / "records").glob("*.npz"))) + 1
    assert s["metrics"]["p1_mean_3_5_pstar"] is None  # stopped before the window: null, with its reason
    assert s["run"]["command"][:3] == ["jaxfsi", "run", "dam-break"]


def test_run_from_a_summary_repeats_the_run(tmp_path):
    first, again = tmp_path / "first", tmp_path / "again"
    assert cli.main(["run", "hydrostatic-tank", "--dx", "0.05", "--t-end", "0.02", "--out", str(first),
                     "--no-progress", "--set", "walls=rigid", "--set", "depth=0.3", "--x64"]) == 0
    assert cli.main(["run", "--from", str(first / "summary.json"), "--out", str(again), "--no-progress"]) == 0
    a, b = strict_json(first / "summary.json"), strict_json(again / "summary.json")
    assert b["run"]["options"] == a["run"]["options"] and b["precision"] == "float64"
    assert b["metrics"] == a["metrics"] and b["n_steps"] == a["n_steps"]
    with pytest.raises(SystemExit, match="not a jaxfsi summary.json"):
        cli.main(["run", "--from", str(first / "frames" / "00000.npz")])


def test_python_run_of_a_scene_built_by_hand_records_no_options():
    scene = small_tank()
    assert scene.get("options") is not None  # built through jaxfsi.scenes
    from jaxfsi.scenes.hydrostatic_tank import hydrostatic_tank

    plain = hydrostatic_tank(dx=0.05, depth=0.3, walls="rigid")
    s = jaxfsi.simulate(plain, n_steps=2, progress=False).summary
    assert s["run"]["scene"] is None and s["run"]["options"] is None and s["run"]["n_steps"] == 2



def test_animate_writes_a_picture_a_frame(tmp_path):
    scene = jaxfsi.scenes.elastic_gate(dx=0.01)
    jaxfsi.simulate(scene, n_steps=2 * scene.save_every, progress=False, out=tmp_path)
    assert cli.main(["animate", str(tmp_path), "--output", str(tmp_path / "gate.gif"), "--fps", "5"]) == 0
    from PIL import Image

    movie = Image.open(tmp_path / "gate.gif")
    assert movie.n_frames == len(jaxfsi.load(tmp_path).frames["t"]) == 3
    with pytest.raises(SystemExit, match="holds no run"):
        cli.main(["animate", str(tmp_path / "nothing")])
