"""The options' groups (:mod:`jaxfsi.options`, and the solid model's choices,
:mod:`jaxfsi.nmm.model`) take each choice by name or as an object and refuse a bad one,
or a value out of range, when made."""

import pytest

import jaxfsi
from jaxfsi.nmm.model import ConsistentMass, PlaneStrain, StVenantKirchhoff


@pytest.mark.parametrize("fraction", [0.0, -0.1, 1.5])
def test_a_lost_fluid_fraction_outside_0_1_is_refused(fraction):
    with pytest.raises(ValueError, match="max_excluded_fraction"):
        jaxfsi.make_scene("x", dx=0.1, fluid=[jaxfsi.rectangle(0, 0, 1, 1)], lower=(-1, -1), upper=(2, 2),
                          v_ref=1.0, t_end=0.1, sph=jaxfsi.SPHOptions(max_excluded_fraction=fraction))


@pytest.mark.parametrize("w", [0.0, -0.5, 1.5])
def test_a_load_relaxation_outside_0_1_is_refused(w):
    with pytest.raises(ValueError, match="load_relaxation"):
        jaxfsi.scenes.elastic_gate(dx=0.01, load_relaxation=w)


def test_every_choice_is_taken_by_name_or_as_the_object_it_names():
    by_name = jaxfsi.SPHOptions(kernel="wendland", wall_model="dummy", integrator="symplectic")
    assert by_name == jaxfsi.SPHOptions(kernel=jaxfsi.WendlandC2(), wall_model=jaxfsi.DummyParticles(),
                                        integrator=jaxfsi.Symplectic())
    assert jaxfsi.InterfaceOptions("reaction").load_model == jaxfsi.coupling.ReactionLoads()
    model = jaxfsi.SolidModel(plane="strain", kinematics="svk", mass="consistent")
    assert model == jaxfsi.SolidModel(plane=PlaneStrain(), kinematics=StVenantKirchhoff(),
                                      mass=ConsistentMass())
    # make_scene with a kernel by name (the README's tour types names): the same fluid as the object's
    kw = dict(dx=0.1, fluid=[jaxfsi.rectangle(0, 0, 0.5, 0.5)], lower=(-1, -1), upper=(2, 2), v_ref=1.0,
              t_end=0.1)
    named = jaxfsi.make_scene("x", sph=jaxfsi.SPHOptions(kernel="cubic"), **kw)
    assert named.fluid.structure.kernel == jaxfsi.CubicSpline()
    assert named.fluid.structure == jaxfsi.make_scene("x", sph=jaxfsi.SPHOptions(kernel=jaxfsi.CubicSpline()),
                                                      **kw).fluid.structure


@pytest.mark.parametrize("group, option, message", [
    (jaxfsi.SPHOptions, {"kernel": "quintic"}, r"kernel must be one of \['cubic', 'gaussian', 'wendland'\]"),
    (jaxfsi.SPHOptions, {"wall_model": 3}, "wall_model must be a AbstractWallModel, got int"),
    (jaxfsi.SPHOptions, {"shepard_every": -1}, "shepard_every must be a non-negative integer"),
    (jaxfsi.SPHOptions, {"h_factor": 0.0}, "h_factor must be a positive number"),
    (jaxfsi.SearchOptions, {"skin": -0.1}, "skin must be a non-negative number"),
    (jaxfsi.SearchOptions, {"max_neighbors": 0}, "max_neighbors must be a positive integer"),
    (jaxfsi.InterfaceOptions, {"load_model": "magic"}, "load_model must be one of"),
    (jaxfsi.SolidModel, {"plane": "shell"}, r"plane must be one of \['strain', 'stress'\]"),
    (jaxfsi.SolidModel, {"kinematics": "neo-hookean"}, r"kinematics must be one of \['linear', 'svk'\]"),
    (jaxfsi.SolidModel, {"order": 1, "mass": "lumped"}, "a lumped mass needs constant cover functions"),
])
def test_a_bad_choice_is_refused_when_its_group_is_made(group, option, message):
    with pytest.raises((ValueError, TypeError), match=message):
        group(**option)


def test_make_scene_refuses_a_group_of_the_wrong_type():
    with pytest.raises(TypeError, match="sph must be a SPHOptions"):
        jaxfsi.make_scene("x", dx=0.1, fluid=[jaxfsi.rectangle(0, 0, 1, 1)], lower=(-1, -1), upper=(2, 2),
                          v_ref=1.0, t_end=0.1, sph={"kernel": "wendland"})
