"""Turek & Hron's CSM3 (:mod:`jaxfsi.scenes.csm3_beam`): the first swing against the
benchmark's reference, and the scene's summary over a short run."""

import jax
import numpy as np
import pytest

import jaxfsi


def test_csm3_first_swing_follows_the_turek_hron_reference():
    from jaxfsi import reference
    from jaxfsi.scenes.csm3_beam import csm3_beam

    scene = csm3_beam(t_end=0.6)
    state, records = jax.jit(lambda s, p: jaxfsi.rollout(s, p, 120, chunk=20))(scene, scene.params)
    t, uy = np.asarray(records.t), np.asarray(records.solid.probes[:, 0, 1])
    ref = reference.turek_hron_csm3()
    window = ref["t_s"] <= 0.6
    r_t, r_uy = ref["t_s"][window], ref["uy_m"][window]
    # The first (deepest) swing: its depth and its time within 5 %; large rotation and
    # all (the tip drops 0.13 m on a 0.35 m beam).
    assert uy.min() == pytest.approx(r_uy.min(), rel=0.05)
    assert t[np.argmin(uy)] == pytest.approx(r_t[np.argmin(r_uy)], rel=0.05)
    assert float(np.max(records.solid.info.newton_residual)) < 1e-6
    # its summary over a run shorter than the benchmark's window: the run's second half
    from jaxfsi.scenes.csm3_beam import metrics

    solid = records.solid
    out, _ = metrics(10.0)(scene, {"t": t, "tip": np.asarray(solid.probes[:, 0]),
                                    "newton_residual": np.asarray(solid.info.newton_residual)}, state, [])
    assert out["window_s"] == pytest.approx([0.5 * t[-1], t[-1]]) and np.isfinite(out["tip_uy_mean_m"])
