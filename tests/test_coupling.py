"""NMM-SPH coupling: virtual particles that follow the solid, the reaction load model's
momentum balance, the paper's hydrostatic tank with NMM walls, and bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfsi
from jaxfsi import coupling
from jaxfsi.nmm import cover as nmm_cover
from jaxfsi.nmm import dynamics, elastic
from jaxfsi.nmm import scene as nmm_scene
from jaxfsi.nmm import step as nmm_step
from jaxfsi.nmm.model import SolidModel
from jaxfsi.params import Params
from jaxfsi.sph import fluid
from jaxfsi.sph.kernels import ModifiedGaussian
from jaxfsi.sph.walls import WallState, crossing, keep_out


def _block(width=1.0, height=0.2, size=0.1):
    mesh = nmm_cover.structured_mesh((0, -height), (width, 0), size)
    body = nmm_cover.build_cover(mesh, jaxfsi.rectangle(0, -height, width, 0))
    model = SolidModel(order=1, plane="strain")
    return body, model


def test_virtual_particles_follow_the_solid_and_turn_with_it():
    body, model = _block()
    iface = coupling.interface(body, [np.array([[0.0, 0.0], [1.0, 0.0]])], 0.05)  # top face, normal +y
    assert iface.n_virtual == 20 and np.allclose(iface.normal0, [0.0, 1.0])
    # A rigid rotation by theta about the origin plus a translation: linear covers
    # reproduce it exactly (d = R x_i - x_i + c, A = R - I).
    theta, c = 0.3, np.array([0.01, -0.02])
    R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    x = body.mesh.nodes[body.patch_node]
    u = np.concatenate([x @ R.T - x + c, np.broadcast_to((R - np.eye(2)).ravel(), (len(x), 4))], axis=1)
    v = np.zeros_like(u)
    v[:, 0] = 2.0  # a uniform velocity
    wall = coupling.virtual_wall(model, iface, jnp.asarray(u), jnp.asarray(v), jnp.zeros_like(jnp.asarray(u)))
    np.testing.assert_allclose(wall.x, np.asarray(iface.x0) @ R.T + c, atol=1e-12)
    np.testing.assert_allclose(wall.normal, np.broadcast_to(R @ [0.0, 1.0], (20, 2)), atol=1e-12)
    np.testing.assert_allclose(wall.v, np.broadcast_to([2.0, 0.0], (20, 2)), atol=1e-12)


def test_pressure_loads_are_eq_10_and_spread_to_the_patches_with_their_resultant():
    body, model = _block()
    iface = coupling.interface(body, [np.array([[0.0, 0.0], [1.0, 0.0]])], 0.05)
    zero = jnp.zeros((body.n_patches, 6))
    wall = coupling.virtual_wall(model, iface, zero, zero, zero)
    p = jnp.linspace(1.0e3, 2.0e3, iface.n_virtual)
    forces = coupling.pressure_loads(wall, p)
    np.testing.assert_allclose(forces[:, 1], -p * 0.05)  # F = -P h n, n = +y
    f = coupling.generalised_force(model, iface, forces, body.n_patches)
    # The translation DOFs collect the resultant (partition of unity).
    np.testing.assert_allclose(jnp.sum(f[:, :2], axis=0), jnp.sum(forces, axis=0), rtol=1e-12)


def test_each_face_of_a_thin_solid_acts_on_its_own_side_only():
    # A plate two spacings thick, wetted above and below, with Adami dummy particles: each
    # face gets its own full layers (overlapping inside the plate and beyond it), and
    # neither its pressure nor its force reaches the fluid on the other side.
    dx, support = 0.01, 0.03
    mesh = nmm_cover.structured_mesh((0, -2 * dx), (0.2, 0), dx)
    body = nmm_cover.build_cover(mesh, jaxfsi.rectangle(0, -2 * dx, 0.2, 0))
    top, bottom = np.array([[0.0, 0.0], [0.2, 0.0]]), np.array([[0.2, -2 * dx], [0.0, -2 * dx]])
    iface = coupling.interface(body, [top, bottom], dx, jaxfsi.DummyParticles(), support)
    up = np.asarray(iface.normal0)[:, 1] > 0
    assert up.sum() == (~up).sum() == 3 * 20
    np.testing.assert_allclose(iface.reach, dx)  # half the plate's thickness
    zero = jnp.zeros((body.n_patches, 6))
    wall = coupling.virtual_wall(SolidModel(order=1, plane="strain"), iface, zero, zero, zero)
    xs = np.arange(0.005, 0.2, dx)
    x_above = np.stack([xs, np.full(20, 0.5 * dx)], axis=1)
    x_below = np.stack([xs, np.full(20, -2.5 * dx)], axis=1)
    x_f = jnp.asarray(np.concatenate([x_below, x_above]))  # the rows below first
    p_f = jnp.asarray(np.r_[np.full(20, 100.0), np.full(20, 800.0)])
    kernel, h = ModifiedGaussian(), 4 * dx / 3  # the deepest layer within reach of its fluid
    params = Params(rho0=1000.0, c0=20.0, alpha=0.0, gravity=(0.0, 0.0))
    rho_f = jnp.full(40, 1000.0)
    idx = jnp.asarray(np.tile(np.arange(40), (iface.n_virtual, 1)))
    p_w = jaxfsi.DummyParticles().pressure(kernel, h, params, wall, x_f, p_f, rho_f, jnp.ones(40, bool), idx)
    np.testing.assert_allclose(p_w[up], 800.0, rtol=1e-12)  # no gravity: the mean of its side's fluid
    np.testing.assert_allclose(p_w[~up], 100.0, rtol=1e-12)

    def below_rates(rows):
        nw = int(rows.sum())
        P = fluid.Particles(
            x=jnp.concatenate([x_f, wall.x[rows]]), v=jnp.zeros((40 + nw, 2)),
            rho=jnp.concatenate([rho_f, jnp.full(nw, 1000.0)]), p=jnp.concatenate([p_f, p_w[rows]]),
            m=jnp.full(40 + nw, 0.1), active=jnp.ones(40 + nw, bool), is_fluid=jnp.arange(40 + nw) < 40,
            normal=jnp.concatenate([jnp.zeros((40, 2)), wall.normal[rows]]), length=jnp.zeros(40 + nw),
            depth=jnp.concatenate([jnp.zeros(40), wall.depth[rows]]),
            reach=jnp.concatenate([jnp.zeros(40), wall.reach[rows]]))
        neighbours = jnp.asarray(np.tile(np.r_[np.arange(20), 40 + np.arange(nw)], (20, 1)))
        return fluid.rates(kernel, h, params, P, neighbours, delta_sph=False, surface_walls=False,
                           spacing=dx)[0]  # the rows below (their neighbours: fluid below, walls)

    pushed = below_rates(np.ones(iface.n_virtual, bool))
    assert float(jnp.min(pushed[:, 1])) < -1.0  # the lower face pushes its fluid down ...
    np.testing.assert_allclose(pushed, below_rates(~up), rtol=1e-12, atol=1e-12)  # ... the upper adds nothing


def test_keep_out_puts_back_a_crossing_but_not_a_particle_beside_a_convex_corner():
    # The free end (normal -y) of a body x >= 0, y >= 0: its first-layer particle at
    # (dx/2, dx/2). A particle 0.2 dx inside goes back out through the face (by the margin);
    # one beside the body's corner (x < 0, in front of its side face), though "behind" the
    # end's plane, stays where it is.
    dx, margin = 0.01, 1e-5
    wall = WallState(x=jnp.array([[0.5 * dx, 0.5 * dx]]), v=jnp.zeros((1, 2)),
                     normal=jnp.array([[0.0, -1.0]]), size=jnp.array([dx * dx]), depth=jnp.array([0.5 * dx]),
                     a=jnp.zeros((1, 2)), reach=jnp.array([1.0]))
    x = jnp.array([[0.5 * dx, 0.2 * dx], [-0.4 * dx, 1.5 * dx]])
    v = jnp.array([[0.0, 0.3], [0.0, -0.3]])
    idx = jnp.array([[2], [2]])
    s, row = crossing(x, wall, idx, 2, dx)
    x_new, v_new, _ = keep_out(x, v, wall, s, row, margin)
    np.testing.assert_allclose(x_new[0], [0.5 * dx, -margin], atol=1e-15)
    np.testing.assert_allclose(v_new[0], [0.0, 0.0], atol=1e-15)  # no velocity into the wall is left
    np.testing.assert_array_equal(x_new[1], x[1])
    np.testing.assert_array_equal(row, [0, 1])
    # The rates' own pairs find the same crossings (the leapfrog's keep-out takes them there).
    P = fluid.Particles(
        x=jnp.concatenate([x, wall.x]), v=jnp.concatenate([v, wall.v]), rho=jnp.full(3, 1000.0),
        p=jnp.zeros(3), m=jnp.full(3, 0.1), active=jnp.ones(3, bool), is_fluid=jnp.arange(3) < 2,
        normal=jnp.concatenate([jnp.zeros((2, 2)), wall.normal]), length=jnp.zeros(3),
        depth=jnp.concatenate([jnp.zeros(2), wall.depth]), reach=jnp.concatenate([jnp.zeros(2), wall.reach]))
    found = fluid.rates(ModifiedGaussian(), dx, Params(rho0=1000.0, c0=20.0), P, idx, delta_sph=False,
                        surface_walls=False, spacing=dx).crossing
    np.testing.assert_allclose(found[0], s, atol=1e-15)
    np.testing.assert_array_equal(found[1], row)


@pytest.mark.parametrize("surface", [True, False])
def test_reactions_are_the_pair_forces_the_wall_puts_on_the_fluid(surface):
    # Fluid particles more than a kernel support apart feel only the wall: m_i (dv_i - g)
    # is then the wall's force on each, and the reactions must sum to minus it; for
    # boundary pieces (virtual particles) and volume particles (dummy) alike.
    kernel, h = ModifiedGaussian(), 0.02
    params = Params(rho0=1000.0, c0=20.0, alpha=0.05, gravity=(0.0, -9.8))
    x_f = np.array([[0.05, 0.012], [0.15, 0.018], [0.25, 0.009]])
    x_w = np.stack([np.arange(0.005, 0.3, 0.01), np.zeros(30)], axis=1)
    n, nf = len(x_f) + len(x_w), len(x_f)
    x = jnp.asarray(np.concatenate([x_f, x_w]))
    rho = jnp.asarray(np.r_[1000.5, 1001.0, 999.8, np.full(30, 1000.2)])
    P = fluid.Particles(
        x=x, v=jnp.zeros((n, 2)).at[:nf, 1].set(-0.1), rho=rho,
        p=jnp.asarray(np.r_[100.0, 200.0, 50.0, np.linspace(150.0, 250.0, 30)]),
        m=jnp.asarray(np.r_[np.full(nf, 0.4), np.full(30, 0.0 if surface else 0.1)]),
        active=jnp.ones(n, bool), is_fluid=jnp.arange(n) < nf,
        normal=jnp.zeros((n, 2)).at[nf:, 1].set(1.0),
        length=jnp.asarray(np.r_[np.zeros(nf), np.full(30, 0.01 if surface else 0.0)]), depth=jnp.zeros(n),
        reach=jnp.full(n, jnp.inf))
    idx = jnp.asarray(np.tile(np.arange(nf, n), (nf, 1)))  # every wall particle a neighbour
    dv, _, reaction, _ = fluid.rates(kernel, h, params, P, idx, delta_sph=False, surface_walls=surface,
                                  spacing=0.01, reactions=True)
    on_fluid = 0.4 * (dv - jnp.asarray(params.gravity))
    assert float(jnp.abs(on_fluid).max()) > 1.0  # the wall does push
    np.testing.assert_allclose(jnp.sum(reaction, axis=0), -jnp.sum(on_fluid, axis=0), rtol=1e-12)


@pytest.fixture(scope="module")
def tank():
    """The paper's tank (5.1) with concrete NMM walls (dummy particles moving with them,
    reaction loads): dx 0.02 m, dt 1e-4 s, 1.1 s."""
    return jaxfsi.simulate(jaxfsi.scenes.hydrostatic_tank(), progress=False).summary


def test_tank_with_nmm_walls_carries_the_hydrostatic_load(tank):
    m = tank["metrics"]
    assert tank["finite"] and tank["cg_converged"] and m["wall_crossings"] == 0
    assert m["bottom_point_load_ref_n"] == pytest.approx(94.08)
    assert m["bottom_point_load_rel_error"] < 0.007 and m["bottom_point_load_max_rel_error"] < 0.007
    assert m["bottom_pressure_ref_pa"] == pytest.approx(4704.0)
    assert m["bottom_pressure_rel_error"] < 0.007
    assert m["interface_force_imbalance_rel"] < 1e-12  # reaction loads: momentum balances


def _solid(cover, model):
    fixed = np.zeros((cover.n_patches, model.dofs_per_patch), bool)
    fixed[nmm_scene.patches_on(cover, (0, -0.2), (1, -0.2))] = True
    return jaxfsi.make_solid_scene("block", cover=cover, model=model,
                                    material=elastic.Material(E=1e9, nu=0.3, rho=1000.0), fixed=fixed,
                                    scheme=dynamics.AVERAGE_ACCELERATION, dt=1e-4, t_end=0.01)


def test_plate_under_a_water_column_deflects_as_plate_theory_and_as_the_solid_alone():
    # the plate (1 m x 0.05 m aluminium, 2 m of water), dx 0.1 m, to 0.5 s
    scene = jaxfsi.scenes.hydrostatic_plate(dx=0.1)
    s = jaxfsi.simulate(scene, progress=False).summary
    m = s["metrics"]
    D = 67.5e9 * 0.05**3 / (12 * (1 - 0.3**2))
    assert m["midspan_deflection_ref_m"] == pytest.approx(9.81 * (1000 * 2.0 + 2700 * 0.05) / (384 * D))
    assert m["midspan_deflection_rel_error"] < 0.05  # thin-plate theory (shear adds ~3 % here)
    # the coupling passes the water's weight exactly: the same as the NMM plate under
    # rho g H as a pressure (measured 0.6 % apart at this fluid resolution, 0.05 % at dx 0.05)
    assert m["midspan_deflection_m"] == pytest.approx(m["midspan_deflection_solid_alone_m"], rel=0.01)
    assert m["midspan_ringing_m"] < 0.1 * m["midspan_deflection_m"]  # rings down, does not grow
    assert m["interface_force_imbalance_rel"] < 1e-12 and s["cg_converged"]


@pytest.mark.filterwarnings("ignore:.*fluid particles were excluded")
def test_average_acceleration_plate_under_water_is_unstable_staggered():
    # the one-step lag of the fluid's load feeds the plate's high modes when the solid's
    # scheme is neutral: why the coupled scenes step the solid with dissipative Newmark
    # (it grows without bound: by 0.13 s it has squeezed 40 % of the water out of its density
    # bounds, which stops the run, before it is flung out of the domain at 0.14 s)
    scene = jaxfsi.scenes.hydrostatic_plate(dx=0.1, newmark_gamma=0.5, t_end=0.3)
    with pytest.raises(jaxfsi.SimulationError,
                       match="runaway solid|non-finite displacement of the solid|of the fluid excluded"):
        jaxfsi.simulate(scene, progress=False)


@pytest.mark.parametrize("v0, message", [(float("nan"), "non-finite displacement of the solid"),
                                         (1e8, "a runaway solid")])
def test_a_solid_that_blows_up_stops_the_run_naming_it(v0, message):
    import equinox as eqx

    scene = jaxfsi.scenes.hydrostatic_plate(dx=0.1, t_end=0.01)
    scene = eqx.tree_at(lambda s: s.solid.v0, scene, scene.solid.v0.at[5, 1].set(v0))
    with pytest.raises(jaxfsi.SimulationError, match=rf"{message}.* at step 1 "):
        jaxfsi.simulate(scene, progress=False)


@pytest.mark.parametrize("wall_model", [jaxfsi.VirtualParticles(), jaxfsi.DummyParticles()])
def test_impedance_is_rho_c_per_unit_length_along_the_normal(wall_model):
    # a uniform velocity of the block (1 m of wetted top face, normal +y) meets rho0 c0 v_n
    # per unit length: the translation DOFs collect rho0 c0 L v_y, nothing along the face
    body, model = _block()
    dx, support = 0.05, 0.15
    iface = coupling.interface(body, [np.array([[0.0, 0.0], [1.0, 0.0]])], dx, wall_model, support)
    length = wall_model.boundary_length(iface.size, dx, support)
    assert float(jnp.sum(length)) == pytest.approx(1.0)
    ne = body.element_patches.shape[0]
    Z = jax.jit(lambda: coupling.impedance(model, iface, 1000.0, 20.0, length, ne))()
    for v, expected in (([0.0, 0.5], [0.0, 1000.0 * 20.0 * 0.5]), ([2.0, 0.0], [0.0, 0.0])):
        w = jnp.zeros((body.n_patches, 6)).at[:, :2].set(jnp.asarray(v))
        f = elastic.apply_elements(Z, jnp.asarray(body.element_patches), w)
        np.testing.assert_allclose(jnp.sum(f[:, :2], axis=0), expected, atol=1e-9)


def test_a_step_with_the_impedance_solves_its_equation():
    # M a1 + K u1 = f - Z (v1 - v0), Newmark's relations: built once (the coupled run's
    # prebuilt system) or in the step, one Newton iteration meets it (linear elasticity)
    body, model = _block()
    scene = _solid(body, model)
    solid, params = scene.solid, scene.params
    iface = coupling.interface(body, [np.array([[0.0, 0.0], [1.0, 0.0]])], 0.05)
    ne = solid.elements.shape[0]
    Z = jax.jit(lambda: coupling.impedance(model, iface, 1000.0, 50.0, iface.size, ne))()
    dt = 1e-4
    state = jax.jit(nmm_step.initial_state)(solid, params, dt)
    v0 = solid.free * jnp.zeros_like(state.motion.v).at[:, 1].set(-0.3)  # moving down, supports at rest
    state = state._replace(motion=state.motion._replace(v=v0))
    push = jnp.zeros_like(state.motion.u).at[:, 1].set(-1e4)
    M = elastic.element_matrices(model, params, solid.quadrature, state.motion.u, ne, 0.0, 1.0)
    K = elastic.element_matrices(model, params, solid.quadrature, state.motion.u, ne, 1.0, 0.0)
    step = jax.jit(lambda constants: nmm_step.step(solid, params, constants, state, dt, dt, extra_force=push,
                                                   impedance=Z)[0])  # compiled: op by op takes 30 s
    built = jax.jit(nmm_step.init)(solid, params, dt, impedance=Z)
    for constants in (built, nmm_step.Constants(None, built.loads)):
        new = step(constants)
        s0, s1 = state.motion, new.motion
        f = nmm_step.external_force(solid, params, dt) + push
        r = (elastic.apply_elements(M, solid.elements, s1.a) + elastic.apply_elements(K, solid.elements, s1.u)
             - f + elastic.apply_elements(Z, solid.elements, s1.v - s0.v))
        damped = elastic.apply_elements(Z, solid.elements, s1.v - s0.v)
        assert float(jnp.max(jnp.abs(damped * solid.free))) > 1e-3 * float(jnp.max(jnp.abs(push)))
        assert float(jnp.max(jnp.abs(r * solid.free))) < 1e-8 * float(jnp.max(jnp.abs(push)))


def test_bad_coupled_input_is_refused_before_any_compute():
    body, model = _block()
    solid = _solid(body, model)
    kw = dict(dx=0.05, lower=(-0.5, -0.5), upper=(1.5, 1.5), v_ref=1.0, t_end=0.01, solid=solid)
    top = np.array([[0.0, 0.0], [1.0, 0.0]])
    with pytest.raises(ValueError, match="the solid overlaps the fluid"):
        jaxfsi.make_scene("x", fluid=[jaxfsi.rectangle(0, -0.1, 1, 0.3)], wetted=[top], **kw)
    with pytest.raises(ValueError, match="outside the fluid's domain"):
        jaxfsi.make_scene("x", fluid=[jaxfsi.rectangle(0.3, 0, 1, 0.3)], wetted=[top],
                          **{**kw, "lower": (0.2, -0.5)})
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


def test_solid_intrusions_counts_a_particle_under_a_wetted_face_not_one_over_an_unwetted_edge():
    # a plate 0.1 m thick, its two side faces wetted (virtual particles every 0.05 m), its
    # top not: inside it under a face counts; over the top, past the faces' ends, and in
    # front of a face do not
    from types import SimpleNamespace

    from jaxfsi import summary

    dx = 0.05
    y = np.arange(0.5 * dx, 1.0, dx)
    wall_x = np.concatenate([np.stack([0.0 * y, y], 1), np.stack([0.0 * y + 0.1, y], 1)])
    normal = np.concatenate([np.tile([-1.0, 0.0], (len(y), 1)), np.tile([1.0, 0.0], (len(y), 1))])
    boundary = (wall_x, normal, np.zeros(len(wall_x)), np.full(len(wall_x), dx))
    structure = SimpleNamespace(kernel=SimpleNamespace(support=2.0), h=0.065, dx=dx)
    scene = SimpleNamespace(fluid=SimpleNamespace(structure=structure))

    def count(*points):
        x = np.array(points, float)
        frames = [(0.0, x, None, np.ones(len(x), bool))]
        return summary.solid_intrusions(scene, frames, [(0.0, None, boundary)])

    assert count((0.03, 0.5)) == 1  # inside, under the left face
    assert count((0.05, 1.02), (-0.03, 0.5), (0.13, 0.3)) == 0  # over the top; in front of either face
    assert count((0.03, 0.5), (0.07, 0.21), (0.05, 1.02)) == 2
