"""A run that blows up stops, naming the step and the quantity (:func:`jaxfsi.simulate`
reads the step's status once a chunk): the fluid's non-finite state, a coupled solid's
non-finite or runaway displacement. A neighbour capacity that overflows mid-run is raised
and the chunk run again, ending as a run given that capacity from the start."""

import numpy as np
import pytest
from helpers import small_tank

import jaxfsi


def test_a_blow_up_is_reported_with_the_step_and_the_quantity():
    import equinox as eqx

    scene = small_tank()
    v = scene.fluid.v.at[3, 0].set(float("nan"))
    scene = eqx.tree_at(lambda s: s.fluid.v, scene, v)
    with pytest.raises(jaxfsi.SimulationError, match=r"non-finite position and velocity .* step 1 "):
        jaxfsi.simulate(scene, n_steps=10, progress=False)


@pytest.mark.parametrize("v0, message", [(float("nan"), "non-finite displacement of the solid"),
                                         (1e8, "a runaway solid")])
def test_a_solid_that_blows_up_stops_the_run_naming_it(v0, message):
    import equinox as eqx

    scene = jaxfsi.scenes.hydrostatic_plate(dx=0.1, t_end=0.01)
    scene = eqx.tree_at(lambda s: s.solid.v0, scene, scene.solid.v0.at[5, 1].set(v0))
    with pytest.raises(jaxfsi.SimulationError, match=rf"{message}.* at step 1 "):
        jaxfsi.simulate(scene, progress=False)


def test_a_capacity_overflow_mid_run_is_raised_and_ends_as_the_wider_run(tmp_path):
    """The dam break sized a neighbour above its need at rest overflows as the front hits the
    wall (t = 0.10 s): the run completes, the raise is in the summary, and it ends bitwise
    as the run given the raised capacity from the start; resumed from a checkpoint written
    after the raise, it ends there too."""
    def scene(max_neighbors):
        return jaxfsi.scenes.dam_break(dx=0.06, max_neighbors=max_neighbors)

    with pytest.warns(UserWarning, match=r"max_neighbors=24 was too small at step \d+: raised to \d+"):
        low = jaxfsi.simulate(scene(24), t_end=0.2, progress=False, out=tmp_path, checkpoint_every=0.1)
    (raise_,) = low.summary["capacity_raised"]
    assert raise_["capacity"] == "max_neighbors" and raise_["from"] == 24 and 0.1 < raise_["t_s"] < 0.2
    assert "stopped" not in low.summary and low.summary["t_end_s"] == pytest.approx(0.2)
    wide = jaxfsi.simulate(scene(raise_["to"]), t_end=0.2, progress=False)
    for a, b in ((low.final.fluid.x, wide.final.fluid.x), (low.final.fluid.rho, wide.final.fluid.rho),
                 (low.records["p1"], wide.records["p1"])):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert low.summary["metrics"] == wide.summary["metrics"]
    resumed = jaxfsi.resume(tmp_path, scene(24), progress=False)
    assert np.array_equal(np.asarray(resumed.final.fluid.x), np.asarray(low.final.fluid.x))
    assert resumed.summary["capacity_raised"] == low.summary["capacity_raised"]
