"""Probes (``--probe KIND:NAME=x,y``, :func:`jaxfsi.probes.added`): a pressure probe at P1
records what the dam break's own sensor does, a velocity and a density probe the Shepard
average of the saved particles, a solid probe what the gate's tip probe does (displacement
and stress, the stress checked against the uniaxial patch test in tests/nmm); written to
``probes.csv``; bad probes refused, naming them, before any compute."""

import numpy as np
import pytest

import jaxfsi
from jaxfsi import cli, probes


@pytest.fixture(scope="module")
def dam_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("probes")
    code = cli.main(["run", "dam-break", "--dx", "0.05", "--t-end", "0.8", "--out", str(out), "--no-progress",
                     "--probe", "p:P1=3.22,0.12", "--probe", "v:mid=1.0,0.1", "--probe", "rho:low=0.2,0.05"])
    assert code == 0
    return out, jaxfsi.load(out)


def test_a_pressure_probe_at_p1_records_the_sensors_pressure(dam_run):
    _, run = dam_run
    # P1 at 0.2 H, to round-off (the sensor evaluates two points at once, the probe one)
    np.testing.assert_allclose(run.records["P1"][:, 0], run.records["p1"][:, 0], rtol=1e-13, atol=1e-9)
    assert np.max(run.records["P1"]) > 1000.0  # the surge has hit the wall
    assert run.summary["run"]["probes"] == ["p:P1=3.22,0.12", "v:mid=1.0,0.1", "rho:low=0.2,0.05"]


def test_velocity_and_density_probes_are_the_shepard_average_of_the_particles(dam_run):
    _, run = dam_run
    kernel, h = jaxfsi.ModifiedGaussian(), 0.05  # the dam break's kernel, h = dx
    f = run.frames
    steps = np.searchsorted(run.records["t"], f["t"][1:] - 1e-12)  # the record of each saved frame's step
    for k, step in enumerate(steps, start=1):
        x, on = f["fluid_x"][k], f["fluid_active"][k]
        gauges = (("mid", (1.0, 0.1), f["fluid_v"][k]), ("low", (0.2, 0.05), f["fluid_rho"][k]))
        for name, point, field in gauges:
            r = np.hypot(*(np.asarray(point) - x).T)
            w = np.where(on & (r < kernel.support * h), np.asarray(kernel.w(r, h)), 0.0)
            expected = (w @ field) / w.sum()
            np.testing.assert_allclose(run.records[name][step, 0], expected, rtol=1e-5, atol=1e-6)


def test_the_csv_holds_every_probe_every_step(dam_run):
    out, run = dam_run
    header = (out / "probes.csv").read_text().splitlines()[0].split(",")
    assert header == ["t_s", "P1_pressure_Pa", "mid_velocity_x_m/s", "mid_velocity_y_m/s",
                      "low_density_kg/m^3"]
    rows = np.loadtxt(out / "probes.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 0], run.records["t"])
    np.testing.assert_allclose(rows[:, 2:4], run.records["mid"][:, 0])
    assert (out / "probes.png").stat().st_size > 0


def test_a_solid_probe_records_the_displacement_and_stress_at_its_point(tmp_path):
    """At the gate's tip: what its own probe records; the stress as the coupled step's
    probes record it; in the CSV, a column per component."""
    scene = probes.added(jaxfsi.scenes.elastic_gate(dx=0.01), ["u:end=0.1025,0.0", "s:end_s=0.1025,0.0"])
    result = jaxfsi.simulate(scene, n_steps=30, progress=False)
    np.testing.assert_allclose(result.records["end"], result.records["tip"], rtol=1e-12, atol=1e-15)
    peak = np.max(np.abs(result.records["tip_stress"]))
    assert peak > 0  # the water has loaded it
    # to round-off: the tip probe's point is 0.1 + 0.0025, the probe's 0.1025
    np.testing.assert_allclose(result.records["end_s_stress"], result.records["tip_stress"], rtol=0,
                               atol=1e-9 * peak)
    header, rows = probes.table(scene, result.records)
    assert header[3:] == ["end_s_stress_xx_Pa", "end_s_stress_yy_Pa", "end_s_stress_xy_Pa"]
    np.testing.assert_allclose(rows[:, 3:], result.records["tip_stress"])


@pytest.mark.parametrize("probe, message", [
    ("p:far=9.0,0.1", "outside the domain"), ("q:x=1.0,0.1", "kind 'q'"), ("p:p1=1.0,0.1", "taken"),
    ("p:bad=1.0", "KIND:NAME=x,y"), ("u:tip=1.0,0.1", "has none")])
def test_a_bad_probe_is_refused_naming_it(probe, message):
    with pytest.raises(ValueError, match=message):
        probes.added(jaxfsi.scenes.dam_break(dx=0.1), [probe])
