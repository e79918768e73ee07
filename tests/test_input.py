"""Bad input is refused before any compute, naming the argument; the CLI contract."""

import json

import numpy as np
import pytest
from helpers import small_tank

import jaxfsi
from jaxfsi import cli

SUMMARY_KEYS = {"scene", "precision", "n_fluid", "n_virtual", "n_patches", "n_elements",
                "n_steps", "dt_s", "t_end_s", "compile_s", "run_s", "particle_steps_per_s",
                "finite", "metrics", "series"}


@pytest.mark.parametrize("dx", [0.0, -0.01, float("nan")])
def test_non_positive_spacing_is_refused(dx):
    with pytest.raises(ValueError, match="dx must be a positive number"):
        jaxfsi.scenes.hydrostatic_tank(dx=dx, walls="rigid")


def test_fluid_outside_the_tank_is_refused():
    with pytest.raises(ValueError, match="does not fit the tank"):
        jaxfsi.scenes.dam_break(L=4.0)
    with pytest.raises(ValueError, match="depth=0.6 exceeds the tank height"):
        jaxfsi.scenes.hydrostatic_tank(depth=0.6, walls="rigid")
    with pytest.raises(ValueError, match="outside the domain"):
        jaxfsi.make_scene("x", dx=0.1, fluid=[jaxfsi.rectangle(0, 0, 2, 1)], lower=(0, 0),
                          upper=(1, 1), v_ref=1.0, t_end=1.0)


def test_fluid_overlapping_a_wall_is_refused():
    wall = np.array([[0.5, 1.0], [0.5, 0.0]])  # a wall through the middle of the block
    with pytest.raises(ValueError, match="fluid overlaps a wall"):
        jaxfsi.make_scene("x", dx=0.05, fluid=[jaxfsi.rectangle(0, 0, 1, 1)], walls=[wall],
                          lower=(-0.5, -0.5), upper=(1.5, 1.5), v_ref=1.0, t_end=1.0)


def test_time_step_above_the_bound_is_refused_unless_forced():
    bound = jaxfsi.scenes.hydrostatic_tank(walls="rigid").dt_bound
    with pytest.raises(ValueError, match=r"dt=.* exceeds the stability bound .*force_dt=True"):
        jaxfsi.scenes.hydrostatic_tank(walls="rigid", dt=1.5 * bound)
    assert jaxfsi.scenes.hydrostatic_tank(walls="rigid", dt=1.5 * bound, force_dt=True).dt == 1.5 * bound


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


def test_a_blow_up_is_reported_with_the_step_and_the_quantity():
    import equinox as eqx

    scene = small_tank()
    v = scene.fluid.v.at[3, 0].set(float("nan"))
    scene = eqx.tree_at(lambda s: s.fluid.v, scene, v)
    with pytest.raises(jaxfsi.SimulationError, match=r"non-finite position and velocity .* step 1 "):
        jaxfsi.simulate(scene, n_steps=10, progress=False)


def test_a_capacity_too_small_stops_the_run_naming_the_value_to_use(tmp_path, capsys):
    code = cli.main(["run", "hydrostatic-tank", "--dx", "0.05", "--t-end", "0.01", "--out",
                     str(tmp_path), "--no-progress", "--set", "max_neighbors=4", "--set", "walls=rigid"])
    assert code == 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["finite"] is True  # stopped on the capacity, not on a blow-up
    assert "max_neighbors=4 is too small" in summary["error"]
    assert "rerun with max_neighbors >=" in capsys.readouterr().err


@pytest.mark.parametrize("fraction", [0.0, -0.1, 1.5])
def test_a_lost_fluid_fraction_outside_0_1_is_refused(fraction):
    with pytest.raises(ValueError, match="max_excluded_fraction"):
        jaxfsi.make_scene("x", dx=0.1, fluid=[jaxfsi.rectangle(0, 0, 1, 1)], lower=(-1, -1), upper=(2, 2),
                          v_ref=1.0, t_end=0.1, sph=jaxfsi.SPHOptions(max_excluded_fraction=fraction))


@pytest.mark.parametrize("w", [0.0, -0.5, 1.5])
def test_a_load_relaxation_outside_0_1_is_refused(w):
    with pytest.raises(ValueError, match="load_relaxation"):
        jaxfsi.scenes.elastic_gate(dx=0.01, load_relaxation=w)
