"""The benchmark command lines refuse bad input before running anything: an
unknown scene or precision, a resolution ladder too fine for this machine's memory
(refused with the estimate), a bad spacing for the peers; a peer not installed is skipped
with a message; the results' tables rendered again from their files."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import jaxfsi

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _run(script, *args, timeout=120):
    return subprocess.run([sys.executable, str(BENCHMARKS / script), *args], capture_output=True,
                          text=True, timeout=timeout, cwd=BENCHMARKS.parent)


@pytest.mark.parametrize("args, message", [
    (("--scenes", "no-such-scene"), "unknown scene no-such-scene; the scenes are: hydrostatic-tank"),
    (("--precision", "float16"), "invalid choice: 'float16'"),
    (("--ladder", "cantilever=0.05,-0.1"), "resolutions must be positive"),
    (("--ladder", "nowhere=0.1"), "unknown scene 'nowhere'"),
])
def test_error_vs_runtime_refuses_bad_arguments(args, message, tmp_path):
    done = _run("error_vs_runtime.py", *args, "--out", str(tmp_path))
    assert done.returncode == 2, done.stderr
    assert message in done.stderr
    assert not any(tmp_path.iterdir())  # nothing ran, nothing written


def test_error_vs_runtime_refuses_a_ladder_too_fine_for_memory(tmp_path):
    """H/1200 is ~5e6 particles: the estimate (from the H/12 rung's counts) is refused."""
    done = _run("error_vs_runtime.py", "--scenes", "dam-break", "--ladder", "dam-break=0.0005",
                "--out", str(tmp_path))
    assert done.returncode == 1, done.stderr
    assert "dam-break at dx = 0.0005 needs an estimated" in done.stderr
    assert "GiB (half this machine's memory); refused before running" in done.stderr
    assert not any(tmp_path.iterdir())


def test_error_vs_runtime_renders_its_results_tables_again(tmp_path):
    """``--render`` writes the tables from the committed results, a ladder refused at every
    rung (the cantilever in float32) as one row."""
    (tmp_path / "error_vs_runtime.json").write_bytes((BENCHMARKS / "results" / "error_vs_runtime.json")
                                                     .read_bytes())
    done = _run("error_vs_runtime.py", "--render", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    table = (tmp_path / "error_vs_runtime.md").read_text()
    assert "| cantilever | tip deflection | float32 | mesh_size every rung |" in table


def test_peers_skip_a_peer_that_is_not_installed_and_run_the_rest(tmp_path):
    """No peer environment: each peer is skipped with a message saying how to set it up, and
    jaxfsi's own rows (the n^2 = 2 column to 0.1 s) are measured and scored: its rows on
    PySPH's numerics (float64, Wendland C2) at every spacing, the others at ``--extra-dx``
    only; a row at PySPH's step rule takes 0.3 h / (c0 + v_ref)."""
    import json
    import os

    env = {**os.environ, "JAXFSI_PEERS": str(tmp_path / "none")}
    done = subprocess.run([sys.executable, str(BENCHMARKS / "peers" / "peers.py"), "--dx", "0.1,0.125",
                           "--t-end", "0.1", "--jaxfsi", "float64:wendland:pysph,float32:gaussian",
                           "--extra-dx", "0.125", "--jax-sph-dx", "0.1", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr
    assert "PySPH skipped: no environment" in done.stderr and "jax-sph skipped: no environment" in done.stderr
    result = json.loads((tmp_path / "peers.json").read_text())
    assert [(r["dx"], r["kernel"]) for r in result["rows"]] == [
        (0.1, "WendlandC2"), (0.125, "WendlandC2"), (0.125, "ModifiedGaussian")]
    row = result["rows"][0]
    assert row["code"] == "jaxfsi, PySPH's dt" and row["outcome"] == "ran" and row["n_fluid"] == 10 * 20
    g, column, h = 9.81, 2.0, 1.3 * 0.1
    c0, v_ref = 10.0 * (2 * g * column) ** 0.5, 2.0 * (g * column) ** 0.5
    assert row["dt_s"] == pytest.approx(0.3 * h / (c0 + v_ref), rel=1e-12)
    assert row["particle_steps_per_s"] > 0 and (tmp_path / "peers.png").exists()
    # Wendland C2 at h = 1.3 dx reaches 2.6 dx: 20 neighbours in a square lattice (5 x 5 less
    # the corners and the particle itself)
    assert row["kernel"] == "WendlandC2" and row["neighbours"] == 20
    assert row["pair_interactions_per_s"] == pytest.approx(20 * row["particle_steps_per_s"])


def test_peers_keep_the_fastest_run_of_a_code_and_every_run_time():
    sys.path.insert(0, str(BENCHMARKS / "peers"))
    try:
        import peers
    finally:
        sys.path.pop(0)
    runs = [{"outcome": "ran", "run_s": 9.0, "n": 1}, {"outcome": "failed", "cause": "x"},
            {"outcome": "ran", "run_s": 7.0, "n": 3}, {"outcome": "ran", "run_s": 8.0, "n": 4}]
    kept = None
    for row in runs:
        kept = peers.fastest(kept, row)
    assert kept["n"] == 3 and kept["run_s_all"] == [9.0, 7.0, 8.0]
    assert peers.fastest(peers.fastest(None, runs[1]), runs[3])["n"] == 4


def test_step_profile_counts_the_elements_a_program_gathers():
    # The gather limit of benchmarks/step_profile.py reads the elements fetched from the
    # compiled program's HLO: two fields gathered at (50, 7) indices fetch 700.
    import jax.numpy as jnp

    sys.path.insert(0, str(BENCHMARKS))
    try:
        import step_profile
    finally:
        sys.path.pop(0)
    idx = jnp.asarray(np.random.default_rng(0).integers(0, 40, (50, 7)), dtype=jnp.int32)
    a, b = jnp.arange(40.0), jnp.arange(40.0) ** 2
    _, cost = step_profile.timer(lambda a, b, i: jnp.sum(a[i] * b[i], axis=1), a, b, idx)
    assert cost["gathered"] == 2 * 50 * 7 and cost["flops"] > 0


def test_peers_refuse_a_bad_spacing(tmp_path):
    done = _run("peers/peers.py", "--dx", "0.04,-1", "--out", str(tmp_path))
    assert done.returncode == 2 and "--dx must lie in (0, 0.2]" in done.stderr
    assert not any(tmp_path.iterdir())


def test_readme_result_blocks_are_generated_from_the_results_files():
    """The result tables and figures of the README and of every page in ``docs/`` are
    ``benchmarks/readme.py``'s output from ``benchmarks/results``, never typed:
    regenerating them changes nothing (each figure linked relative to its page)."""
    spec = importlib.util.spec_from_file_location("readme", BENCHMARKS / "readme.py")
    readme = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(readme)
    pages = readme.pages()
    assert pages[0] == BENCHMARKS.parent / "README.md" and len(pages) > 1
    assert "headline" in readme.names(pages[0].read_text())
    blocks = set()
    for page in pages:
        text = page.read_text()
        blocks.update(readme.names(text))
        assert readme.render(text, page) == text, f"{page.name}: run python benchmarks/readme.py"
    # every results file with a table is shown somewhere
    assert {p.stem for p in readme.RESULTS.glob("*.md")} <= blocks


def test_purpose_built_steps_reproduce_the_builders_runs():
    """The pruned path ``benchmarks/pruning.py`` times the builder against does the same
    work: the purpose-built fluid step (the dam break: 31 steps, Shepard's density once)
    and solid step (the dynamic cantilever: 200 steps) reproduce ``jaxfsi.rollout``'s run
    and records to round-off, from the same state."""
    import jax


    sys.path.insert(0, str(BENCHMARKS))
    import purpose_built

    dam_break = jaxfsi.scenes.dam_break(dx=0.1)
    state = jax.jit(jaxfsi.initial_state)(dam_break, dam_break.params)
    (x, v, rho), records = jax.jit(purpose_built.fluid_rollout(dam_break, 31))(state)
    end, expected = jaxfsi.rollout(dam_break, None, 31, state)
    assert np.abs(x - end.fluid.x).max() < 1e-12 and np.abs(rho - end.fluid.rho).max() < 1e-9 * 1000.0
    assert np.abs(v - end.fluid.v).max() < 1e-10
    np.testing.assert_allclose(records["p1"], expected.observers["p1"], rtol=1e-9, atol=1e-6)

    beam = jaxfsi.scenes.cantilever(mesh_size=0.1, dynamic=True)
    state = jax.jit(jaxfsi.initial_state)(beam, beam.params)
    (u, _, _), (probes, energy, _) = jax.jit(purpose_built.solid_rollout(beam, 200))(state)
    end, expected = jaxfsi.rollout(beam, None, 200, state)
    u_end, rec = end.solid.motion.u, expected.solid
    assert np.abs(u - u_end).max() < 1e-9 * np.abs(u_end).max()
    np.testing.assert_allclose(probes, rec.probes, rtol=1e-8, atol=1e-9 * np.abs(rec.probes).max())
    np.testing.assert_allclose(energy, rec.energy, rtol=1e-8)
