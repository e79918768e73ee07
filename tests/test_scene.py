"""Bad input to :func:`jaxfsi.make_scene` and :func:`jaxfsi.make_solid_scene` (and to the
built-in scenes, which check theirs the same way) is refused before any compute, naming
the argument: a spacing, fluid outside its tank or domain or overlapping a wall, a time
step above the bound, a coupled solid overlapping its fluid or wetted off its boundary,
what a cracking solid cannot carry, sensors outside the domain or the body."""

import numpy as np
import pytest
from helpers import block, clamped_block, water_column

import jaxfsi
from jaxfsi import coupling
from jaxfsi.nmm import cover as nmm_cover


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


def test_bad_coupled_input_is_refused_before_any_compute():
    body, model = block()
    solid = clamped_block(body, model)
    kw = dict(dx=0.05, lower=(-0.5, -0.5), upper=(1.5, 1.5), v_ref=1.0, t_end=0.01, solid=solid)
    top = np.array([[0.0, 0.0], [1.0, 0.0]])
    with pytest.raises(ValueError, match="the solid overlaps the fluid"):
        jaxfsi.make_scene("x", fluid=[jaxfsi.rectangle(0, -0.1, 1, 0.3)], wetted=[top], **kw)
    with pytest.raises(ValueError, match="outside the fluid's domain"):
        jaxfsi.make_scene("x", fluid=[jaxfsi.rectangle(0.3, 0, 1, 0.3)], wetted=[top],
                          **{**kw, "lower": (0.2, -0.5)})
    with pytest.raises(ValueError, match="has the solid on its left, where the fluid goes"):
        jaxfsi.make_scene("x", fluid=[jaxfsi.rectangle(0, 0, 1, 0.3)], wetted=[top[::-1]], **kw)
    with pytest.raises(ValueError, match="leaves the solid's boundary"):
        jaxfsi.make_scene("x", fluid=[jaxfsi.rectangle(0, 0.1, 1, 0.3)],
                          wetted=[np.array([[0.0, 0.05], [1.0, 0.05]])], **kw)
    with pytest.raises(ValueError, match="load_model"):
        jaxfsi.make_scene("x", fluid=[jaxfsi.rectangle(0, 0, 1, 0.3)], wetted=[top],
                          interface=jaxfsi.InterfaceOptions(load_model="magic"), **kw)
    thin = nmm_cover.build_cover(nmm_cover.structured_mesh((0.5, -0.2), (0.506, 0.0), 0.006),
                                 jaxfsi.rectangle(0.5, -0.2, 0.506, 0.0))  # 6 mm, thinner than dx
    wrapped = np.array([[0.5, -0.2], [0.5, 0.0], [0.506, 0.0], [0.506, -0.2]])
    with pytest.raises(ValueError, match="gets no dummy particle"):
        coupling.interface(thin, [wrapped], 0.05, jaxfsi.DummyParticles(), 0.15)
    with pytest.raises(ValueError, match="the interface's impedance .*has none"):
        jaxfsi.make_scene("x", fluid=[jaxfsi.rectangle(0, 0, 1, 0.3)],
                          interface=jaxfsi.InterfaceOptions(impedance=True),
                          **{k: v for k, v in kw.items() if k != "solid"})


@pytest.mark.parametrize("group, option, message", [
    ("interface", {"impedance": True}, "the interface's impedance is built on the uncut elements"),
    ("sph", {"wall_model": jaxfsi.VirtualParticles(hydrostatic=True)},
     "a hydrostatic wall model's added mass"),
])
def test_a_solid_that_may_crack_is_refused_what_is_built_on_its_uncut_elements(monkeypatch, group, option,
                                                                               message):
    # the hanging block (a crack across it) with one option of a group changed
    import dataclasses
    import importlib

    scene_module = importlib.import_module("jaxfsi.scenes.hanging_block")

    def changed(*args, **kw):
        return jaxfsi.make_scene(*args, **{**kw, group: dataclasses.replace(kw[group], **option)})

    monkeypatch.setattr(scene_module, "make_scene", changed)
    with pytest.raises(ValueError, match=message):
        scene_module.hanging_block()


def test_sensors_outside_the_domain_or_the_body_are_refused():
    with pytest.raises(ValueError, match="outside the domain"):
        water_column(observers=[("p", jaxfsi.PressureProbe(((2.0, 0.05),)))])
    beam = jaxfsi.scenes.cantilever(mesh_size=0.05)
    with pytest.raises(ValueError, match="outside the body"):
        jaxfsi.make_solid_scene("beam", cover=beam.solid.cover, model=beam.solid.structure.model,
                                        material=beam.params, fixed=~np.asarray(beam.solid.free, bool),
                                        probes=[("off", (0.5, 0.3))])
