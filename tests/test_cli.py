"""The command line (``jaxfsi list``, ``jaxfsi run``, ``jaxfsi calibrate``): the summary's
and the calibration's contracts and the figures it writes, a capacity too small reported
with the value to use, and the unknown scene, option, case or value it refuses."""

import json

import pytest

from jaxfsi import cli

SUMMARY_KEYS = {"scene", "precision", "n_fluid", "n_virtual", "n_patches", "n_elements",
                "n_steps", "dt_s", "t_end_s", "compile_s", "run_s", "particle_steps_per_s",
                "finite", "metrics", "series"}


def test_unknown_scene_and_option_are_refused(capsys):
    with pytest.raises(SystemExit, match="unknown scene 'dam-brake'"):
        cli.main(["run", "dam-brake"])
    with pytest.raises(SystemExit, match="unknown option 'depht'"):
        cli.main(["run", "hydrostatic-tank", "--set", "depht=0.3"])
    with pytest.raises(SystemExit, match="wall_model must be"):
        cli.main(["run", "hydrostatic-tank", "--set", "wall_model=foam"])
    with pytest.raises(SystemExit, match="--dx must be positive"):
        cli.main(["run", "hydrostatic-tank", "--dx", "-1"])


def test_cli_run_writes_the_summary_contract_and_figures(tmp_path):
    out = tmp_path / "tank"
    # NMM tank walls with the paper's virtual particles and eq. 10 loads
    code = cli.main(["run", "hydrostatic-tank", "--dx", "0.05", "--t-end", "0.05", "--out",
                     str(out), "--no-progress", "--set", "depth=0.3", "--set", "kernel=wendland",
                     "--set", "wall_model=virtual", "--set", "load_model=pressure"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["scene"] == "hydrostatic-tank"  # (was the last observer's name: "energy")
    assert summary["finite"] is True and summary["n_fluid"] == 10 * 6
    assert {"bottom_pressure_pa", "bottom_pressure_ref_pa", "bottom_pressure_rel_error",
            "rms_speed_m_s"} <= set(summary["metrics"])
    assert summary["metrics"]["bottom_pressure_ref_pa"] == pytest.approx(1000 * 9.8 * 0.3)
    # eq. 10 loads are not the reaction of the virtual particles' forces on the fluid:
    # the gap is reported
    assert summary["n_patches"] > 0 and summary["load_model"] == "pressure"
    assert 0.01 < summary["metrics"]["interface_force_imbalance_rel"] < 1.0
    assert (out / "snapshots.png").stat().st_size > 0
    assert (out / "bottom_pressure.png").stat().st_size > 0
    assert (out / "bottom_load.png").stat().st_size > 0


def test_cli_lists_the_scenes(capsys):
    assert cli.main(["list"]) == 0
    listed = capsys.readouterr().out
    assert "dam-break" in listed and "hydrostatic-tank" in listed
    assert {"hydrostatic-plate", "dam-break-elastic", "elastic-gate"} <= set(listed.split())


def test_a_capacity_below_the_initial_need_is_refused_naming_the_value_to_use(tmp_path):
    with pytest.raises(SystemExit, match="max_neighbors=4 is too small: a particle has 20 neighbours at "
                                         "t = 0; use max_neighbors >= 25"):
        cli.main(["run", "hydrostatic-tank", "--dx", "0.05", "--t-end", "0.01", "--out", str(tmp_path),
                  "--no-progress", "--set", "max_neighbors=4", "--set", "walls=rigid", "--set", "depth=0.3"])
    assert not (tmp_path / "summary.json").exists()  # refused before the run


def test_cli_runs_a_solid_scene_and_writes_the_contract(tmp_path):
    import json

    from jaxfsi import cli

    args = ["run", "cantilever", "--x64", "--dx", "0.05", "--out", str(tmp_path), "--no-progress"]
    assert cli.main(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("scene", "precision", "n_fluid", "n_virtual", "n_patches", "n_elements", "n_steps", "dt_s",
                "t_end_s", "compile_s", "run_s", "particle_steps_per_s", "finite", "metrics", "series"):
        assert key in summary
    for key in ("tip_deflection_m", "tip_deflection_ref_m", "tip_deflection_rel_error", "cg_iterations_max",
                "cg_residual_max"):
        assert key in summary["metrics"]
    assert set(summary["series"]["tip"]) == {"t", "ux", "uy"}
    assert summary["n_patches"] > 0 and summary["metrics"]["tip_deflection_rel_error"] < 0.01
    assert (tmp_path / "deformed.png").stat().st_size > 0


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


@pytest.mark.parametrize("scene", sorted(__import__("jaxfsi").scenes.REGISTRY))
def test_every_scene_runs_by_its_bare_command_to_a_strict_summary(scene, tmp_path):
    # the scene's own defaults, only the end shortened (the suite's time)
    assert cli.main(["run", scene, "--t-end", "0.002", "--out", str(tmp_path), "--no-progress"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text(),
                         parse_constant=lambda token: pytest.fail(f"not strict JSON: {token}"))
    assert summary["run"]["scene"] == scene and summary["finite"] is True


def test_a_scene_that_needs_float64_turns_it_on_and_a_bad_option_is_named(tmp_path):
    import subprocess
    import sys

    run = [sys.executable, "-m", "jaxfsi", "run", "cantilever", "--out", str(tmp_path), "--no-progress"]
    done = subprocess.run(run, capture_output=True, text=True, timeout=600)  # a float32 process
    assert done.returncode == 0, done.stderr
    assert "cantilever needs float64" in done.stderr
    assert json.loads((tmp_path / "summary.json").read_text())["precision"] == "float64"
    with pytest.raises(SystemExit, match="nu"):
        cli.main(["run", "cantilever", "--set", "nu=0.5", "--out", str(tmp_path)])


def test_show_lists_a_scenes_options_with_defaults_and_units_and_list_whole_sentences(capsys):
    assert cli.main(["show", "dam-break"]) == 0
    shown = capsys.readouterr().out
    assert "``" not in shown and ":func:" not in shown
    lines = {line.split()[0]: line for line in shown.splitlines() if line.startswith("  ")}
    assert "0.6" in lines["H"] and "[m]" in lines["H"] and "[Pa]" in lines["E"]
    assert cli.main(["list"]) == 0
    for line in capsys.readouterr().out.splitlines():
        assert line.rstrip().endswith((".", ")")), line  # a whole sentence, not one cut at a line end
    with pytest.raises(SystemExit) as version:
        cli.main(["--version"])
    assert version.value.code == 0 and "jaxfsi " in capsys.readouterr().out
