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


def test_a_fluid_region_the_lattice_stops_short_of_is_refused_with_a_dx_that_fits():
    """Walhorn's 0.146 m x 0.292 m column at dx 4 mm would hold 0.144 m of water (36
    columns of particles): refused, naming the edge, the lattice lines beside it and a dx
    that fits (0.146 / 37 m); at that dx the particles fill it, their area the column's."""
    column = jaxfsi.rectangle(0.0, 0.0, 0.146, 0.292)
    kw = dict(fluid=[column], walls=[np.array([[0, 0.6], [0, 0], [0.584, 0], [0.584, 0.6]])],
              lower=(-0.05, -0.05), upper=(0.65, 0.65), v_ref=2.4, t_end=0.1)
    with pytest.raises(ValueError, match=r"edge x = 0.146 m lies between the particle lattice's lines "
                                         r"x = 0.144 and 0.148 m .*dx = 0.00394595 m fits its edges"):
        jaxfsi.make_scene("column", dx=0.004, **kw)
    scene = jaxfsi.make_scene("column", dx=0.146 / 37, **{**kw, "walls": [np.array(
        [[0, 0.6], [0, 0], [0.146 * 4, 0], [0.146 * 4, 0.6]])]})
    assert scene.n_fluid == 37 * 74
    assert float(np.sum(scene.fluid.volume)) == pytest.approx(0.146 * 0.292, rel=1e-12)


def test_make_scene_defaults_are_the_shipped_coupled_scenes():
    """SPHOptions() and InterfaceOptions() are what the elastic gate, the hydrostatic plate,
    the NMM tank and the elastic dam break are built with."""
    sph, interface = jaxfsi.SPHOptions(), jaxfsi.InterfaceOptions()
    for scene in (jaxfsi.scenes.elastic_gate(dx=0.01), jaxfsi.scenes.hydrostatic_plate(),
                  jaxfsi.scenes.hydrostatic_tank()):
        S = scene.fluid.structure
        assert (S.kernel, S.h / S.dx, S.walls, S.delta_sph, S.shepard_every, type(S.integrator)) == (
            sph.kernel, pytest.approx(sph.h_factor), sph.wall_model, sph.delta_sph, sph.shepard_every,
            type(sph.integrator))
        assert scene.interface.load_model == interface.load_model


def test_a_coupled_solid_weighs_what_the_fluids_gravity_says_unless_set():
    body, model = block()
    fixed = np.zeros((body.n_patches, model.dofs_per_patch), bool)
    fixed[jaxfsi.nmm.scene.patches_on(body, (0, -0.2), (1, -0.2))] = True
    kw = dict(dx=0.05, fluid=[jaxfsi.rectangle(0, 0, 1, 0.3)], wetted=[np.array([[0.0, 0.0], [1.0, 0.0]])],
              lower=(-0.5, -0.5), upper=(1.5, 1.5), v_ref=1.0, t_end=0.01,
              params=jaxfsi.Params(gravity=(0.0, -3.0)))

    def coupled(**gravity):
        # a dynamic solid for coupling needs no dt or t_end: it steps with the fluid, to its end
        solid = jaxfsi.make_solid_scene("block", cover=body, model=model, fixed=fixed,
                                        material=jaxfsi.Material(E=1e9, nu=0.3, rho=1000.0, **gravity),
                                        scheme=jaxfsi.nmm.dynamics.AVERAGE_ACCELERATION)
        return solid, jaxfsi.make_scene("x", solid=solid, **kw)

    solid, scene = coupled()
    assert np.array_equal(scene.params.solid.gravity, [0.0, -3.0])
    assert np.array_equal(coupled(gravity=(0.0, 0.0))[1].params.solid.gravity, [0.0, 0.0])
    # the same material without gravity passed to the run gets the fluid's, as the scene did
    assert jaxfsi.simulate(scene, n_steps=2, progress=False,
                           params=scene.params.replace(solid=jaxfsi.Material(E=1e9, nu=0.3, rho=1000.0))
                           ).summary["finite"]
    with pytest.raises(ValueError, match="the solid scene 'block' has no dt: give make_solid_scene a dt"):
        jaxfsi.simulate(solid, progress=False)


def test_the_dam_breaks_kernel_and_smoothing_length_are_its_to_choose():
    # PySPH's dam break (benchmarks/peers): Wendland C2 at h = 1.3 dx, not the kernel's own 2.2
    S = jaxfsi.scenes.dam_break(dx=0.06, kernel="wendland", h_factor=1.3).fluid.structure
    assert type(S.kernel).__name__ == "WendlandC2" and S.h == pytest.approx(1.3 * 0.06)
    assert jaxfsi.scenes.dam_break(dx=0.06, kernel="wendland").fluid.structure.h == pytest.approx(2.2 * 0.06)


def test_a_run_with_nu_is_refused_where_the_scene_left_the_laminar_viscosity_out():
    # The dam break is inviscid (nu = 0): its step leaves Morris's term out, so a run asked
    # for with nu > 0 would ignore it; it is refused, naming the option that keeps it.
    scene = jaxfsi.scenes.dam_break(dx=0.06)
    assert not scene.fluid.structure.laminar_viscosity
    viscous = scene.params.replace(nu=1e-6)
    with pytest.raises(ValueError, match="laminar_viscosity=True"):
        jaxfsi.rollout(scene, viscous, 1)
    kept = jaxfsi.make_scene("column", **_column_kwargs(sph=jaxfsi.SPHOptions(laminar_viscosity=True)))
    assert kept.fluid.structure.laminar_viscosity
    assert jaxfsi.make_scene("column", **_column_kwargs(
        params=jaxfsi.Params(nu=1e-6))).fluid.structure.laminar_viscosity


def _column_kwargs(**overrides):
    kwargs = dict(dx=0.05, fluid=[jaxfsi.rectangle(0.0, 0.0, 0.2, 0.2)], lower=(-0.1, -0.1), upper=(0.5, 0.5),
                  v_ref=1.0, t_end=0.1)
    kwargs.update(overrides)
    return kwargs
