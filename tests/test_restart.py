"""Restart: a run checkpointed every so often (``checkpoint_every``) and resumed from its
last checkpoint (:func:`jaxfsi.resume`) ends bitwise equal (float64) to the same run
uninterrupted — a fluid, a coupled and a cracking scene — its records, frames and
summary too; ``jaxfsi resume`` does the same from the command line."""

import json

import jax
import numpy as np
import pytest

import jaxfsi
from jaxfsi import cli

CASES = {  # name -> the scene and its run's chunks (a checkpoint after all but the last one)
    "fluid": (lambda: jaxfsi.scenes.dam_break(dx=0.05), 3),
    "coupled": (lambda: jaxfsi.scenes.elastic_gate(dx=0.01), 3),
    # the crack grows on both sides of the checkpoint (tests/golden.py's koyna-hydrostatic)
    "cracking": (lambda: jaxfsi.scenes.koyna_dam(mesh_size=3.0, dt=0.02, reservoir="hydrostatic", t0=2e5), 8),
}


def _leaves_equal(a, b):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    assert len(la) == len(lb)
    return all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb))


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_resumed_run_ends_bitwise_where_the_run_uninterrupted_ends(case, tmp_path):
    build, n_chunks = CASES[case]
    scene = build()
    n_steps = n_chunks * scene.save_every + 1  # and a short last chunk
    every = (n_chunks - 1) * scene.save_every * scene.dt
    whole = jaxfsi.simulate(scene, n_steps=n_steps, progress=False, out=tmp_path, checkpoint_every=every)
    meta = json.loads((tmp_path / "checkpoint" / "meta.json").read_text())
    done = meta["steps_done"]
    assert done == (n_chunks - 1) * scene.save_every
    written = jaxfsi.load(tmp_path)
    again = jaxfsi.resume(tmp_path, scene, progress=False)
    assert _leaves_equal(whole.final, again.final)
    for name, value in whole.records.items():
        np.testing.assert_array_equal(again.records[name], value, err_msg=name)
    drop = ("compile_s", "run_s", "particle_steps_per_s")
    assert {k: v for k, v in again.summary.items() if k not in drop} == \
        {k: v for k, v in whole.summary.items() if k not in drop}
    resumed = jaxfsi.load(tmp_path)
    assert resumed.frames.keys() == written.frames.keys()
    for name, value in written.frames.items():
        np.testing.assert_array_equal(resumed.frames[name], value, err_msg=name)
    if case == "cracking":  # the topology and the crack went through the checkpoint
        events = whole.records["growth_events"]
        assert np.sum(events[:done]) > 0 and np.sum(events[done:]) > 0, np.nonzero(events)


def test_jaxfsi_resume_continues_a_checkpointed_run(tmp_path):
    args = ["--out", str(tmp_path), "--no-progress"]
    assert cli.main(["run", "hydrostatic-tank", "--dx", "0.05", "--set", "depth=0.3", "--set", "walls=rigid",
                     "--t-end", "0.05", "--checkpoint-every", "0.02", "--x64", *args]) == 0
    whole = json.loads((tmp_path / "summary.json").read_text())
    assert cli.main(["resume", str(tmp_path), "--no-progress"]) == 0
    again = json.loads((tmp_path / "summary.json").read_text())
    assert again["metrics"] == whole["metrics"] and again["n_steps"] == whole["n_steps"]
    with pytest.raises(SystemExit, match="no checkpoint"):
        cli.main(["resume", str(tmp_path / "nothing")])
