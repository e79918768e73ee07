"""A run that blows up stops, naming the step and the quantity (:func:`jaxfsi.simulate`
reads the step's status once a chunk): the fluid's non-finite state, a coupled solid's
non-finite or runaway displacement."""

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
