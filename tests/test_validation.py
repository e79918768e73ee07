"""The paper's dam break with rigid walls against its references.

Dam break (paper 5.2), the README's main job: pressure at Buchner's sensor P1 against
the measurement; no particle crosses a wall. (The tank: ``test_validation_tank.py``.)
The suite runs it at H/25 (1250 particles): the main job's H/50 (5000 particles, twice the
steps) took 5 of the suite's 15 minutes on two cores and meets the same bounds (the
README's dam-break section: rise at t* = 2.61 against 2.62 measured, no crossing).
"""

import json
import subprocess
import sys

import numpy as np
import pytest


@pytest.fixture(scope="module")
def dam(tmp_path_factory):
    """The main job of the README, as a user runs it (float32, through the command line),
    at H/25."""
    out = tmp_path_factory.mktemp("dam-break")
    subprocess.run([sys.executable, "-m", "jaxfsi.cli", "run", "dam-break", "--dx", "0.024", "--out",
                    str(out), "--no-progress"], check=True)
    assert (out / "p1_pressure.png").stat().st_size > 0
    assert (out / "snapshots.png").stat().st_size > 0
    return json.loads((out / "summary.json").read_text())


def test_dam_break_no_particle_crosses_a_wall(dam):
    assert dam["precision"] == "float32" and dam["n_fluid"] == 1250
    assert dam["metrics"]["wall_crossings"] == 0
    assert dam["excluded"]["left_domain"] == 0


def test_dam_break_p1_rise_against_buchner(dam):
    m = dam["metrics"]
    assert m["p1_rise_tstar_ref"] == pytest.approx(2.619, abs=1e-3)
    assert abs(m["p1_rise_tstar"] - m["p1_rise_tstar_ref"]) <= 0.25


#: the perturbed members of the plateau's ensemble: the column's positions moved by 1e-5 dx
#: (seeded), run as the main job is (float32, a process each)
_PERTURBED = """
import json, sys
import equinox as eqx, jax.numpy as jnp, numpy as np
import jaxfsi
scene = jaxfsi.scenes.dam_break(dx=0.024)
shift = 1e-5 * 0.024 * np.random.default_rng(int(sys.argv[1])).standard_normal(scene.fluid.x.shape)
scene = eqx.tree_at(lambda s: s.fluid.x, scene, scene.fluid.x + jnp.asarray(shift, scene.fluid.x.dtype))
print(json.dumps(jaxfsi.simulate(scene, progress=False).summary["metrics"]["p1_mean_3_5_pstar_rel_error"]))
"""


def test_dam_break_p1_plateau_against_buchner(dam):
    """P1 read at 0.2 H, where the peers that compare with this record read it. At H/25 the
    plateau's mean varies from one realisation of the splash to another: columns moved by
    1e-5 dx read errors from 0.06 to 0.16 (float32; float64 0.07 to 0.10), so the bound is
    held by the mean of an ensemble, the main job's run and two perturbed ones."""
    runs = [subprocess.Popen([sys.executable, "-c", _PERTURBED, str(seed)], stdout=subprocess.PIPE, text=True)
            for seed in (1, 2)]
    errors = [dam["metrics"]["p1_mean_3_5_pstar_rel_error"]]
    for run in runs:
        out, _ = run.communicate()
        assert run.returncode == 0
        errors.append(json.loads(out.strip().splitlines()[-1]))
    print("P1 plateau errors of the ensemble:", errors)
    assert np.mean(errors) <= 0.15


def test_dam_break_series(dam):
    s = dam["series"]
    assert len(s["p1"]["t_star"]) == len(s["p1"]["p_star"]) > 1000
    assert s["p1"]["t_star"][-1] >= 7.0
    front = np.asarray(s["front"]["x_over_H"])
    assert len(front) == len(s["front"]["t_star"])
    assert front[0] == pytest.approx(2.0, abs=0.05)  # the column's front, L/H = 2
    assert front.max() == pytest.approx(3.22 / 0.6, abs=0.05)  # reaches the far wall
