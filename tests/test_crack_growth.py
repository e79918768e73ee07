"""Cracks growing in the NMM solid, quasi-static: static solves on the topology
in arrays under a fixed load, a growth call between them, until the crack stops or runs
through; the critical load is the one at which the stress ahead of the notch reaches t0
(by linearity from one solve). A notched plate in uniaxial tension: nothing grows at 0.9
of it; at 1.1 the crack runs straight across, within one element of the notch's line, in
tension, the solve and the growth step compiling once whatever the crack does; released,
its two pieces move apart as free bodies. A notched beam in three-point bending: the
crack runs from the notch toward the load point."""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfsi
from jaxfsi.nmm import contact, cover, crack, dynamics, elastic, fracturing, topology
from jaxfsi.nmm import scene as nmm_scene
from jaxfsi.nmm.discretisation import Discretisation
from jaxfsi.nmm.model import SolidModel

H = 1.0 / 9.0  # mesh lines on the specimens' edges, none on the notches' lines
# the tip stress's radii: the check on the mean within 1.5 H; the direction on the mean within
# 4 H (at 2 H and 3 H the plate's path drifts two elements off its line by the far edge: the
# mesh's diagonals bias each step, and an edge crack's straight path is unstable in tension)
RADIUS, DIRECTION_RADIUS = 1.5 * H, 4 * H
RULE = fracturing.GrowthRule(RADIUS, DIRECTION_RADIUS, 1e-9)
MODEL = SolidModel(order=0, plane="stress")
# shear far off: tension governs
MATERIAL = elastic.Material(E=1.0e9, nu=0.2, rho=1.0, t0=1.0e6, cohesion=1.0e8, phi=np.radians(30.0))


class Specimen(NamedTuple):
    body: cover.Cover
    free: jax.Array
    load: elastic.Points
    forces: jax.Array
    P: int


def _specimen(width, height, supports, loads, spare=80):
    """A ``width`` x ``height`` [m] body on an H cover; ``supports``: (point, axes) pinning the
    patch of the node nearest each point; ``loads(body)``: pairs (points (n, 2), forces
    (n, 2)) [N/m]."""
    mesh = cover.structured_mesh((0.0, 0.0), (width, height), H)
    body = cover.build_cover(mesh, np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]]))
    P = body.n_patches + spare
    node = body.mesh.nodes[body.patch_node]
    fixed = np.zeros((P, 2), bool)
    for point, axes in supports:
        fixed[np.argmin(np.linalg.norm(node - np.asarray(point), axis=1)), list(axes)] = True
    free = jnp.asarray(np.where(np.arange(P)[:, None] < body.n_patches, ~fixed, False), float)
    pairs = loads(body)
    x = np.concatenate([np.reshape(p, (-1, 2)) for p, _ in pairs])
    f = np.concatenate([np.reshape(q, (-1, 2)) for _, q in pairs])
    return Specimen(body, free, elastic.probe(body, x), jnp.asarray(f), P)


def _notch(spec: Specimen, mouth, tip):
    """The topology with the notch mouth -> tip cut in the step, the cracks, and the free
    mask of its patches (those it split off free like the ones they came from)."""
    spare = spec.P - spec.body.n_patches
    fr = fracturing.prepare(spec.body, MODEL, [np.array([mouth, tip])], RULE, spare_elements=spare,
                            spare_patches=spare, crack_capacity=64)
    return fr.topology, fr.cracks, spec.free[fr.source]


def _solver(spec: Specimen, material=MATERIAL):
    options = dynamics.SolverOptions(rtol=1e-10)

    @jax.jit
    def solve(topo, free, scale):
        f = elastic.nodal_force(MODEL, topology.relocate(topo, spec.load), scale * spec.forces, spec.P)
        D = Discretisation(MODEL, topo.points, topo.element_patches, free)
        u, info = dynamics.static_solve(D, material, f, jnp.zeros((spec.P, 2)), options)
        return u, info.converged

    @jax.jit
    def grow(topo, cracks, u):
        return crack.grow(MODEL, material, topo, cracks, u, 1e-9, RADIUS, DIRECTION_RADIUS)

    return solve, grow


def _critical(solve, topo, free, cracks):
    """The load factor at which the stress ahead of the tip reaches t0."""
    u, ok = solve(topo, free, 1.0)
    assert bool(ok)
    stress = crack.tip_stress(MODEL, MATERIAL, topo, u, cracks.tip[0], cracks.heading[0], RADIUS)
    return float(MATERIAL.t0[0]) / float(crack.principal(stress)[0])


def _load_until_it_stops(solve, grow, topo, free, cracks, scale, done, rising=False, events=60):
    """Solve and grow under the load ``scale`` until ``done(tip)`` or the tip stops; with
    ``rising`` (load control), a tip that stops gets the load at which it grows again (the
    stress ahead reaching t0, by linearity) and runs on. Returns the topology, the cracks
    and the largest load."""
    top = scale
    for _ in range(events):
        u, ok = solve(topo, free, scale)
        assert bool(ok)
        grown, more, _, source, grew = grow(topo, cracks, u)
        if not bool(grew[0]):
            if not rising:
                break
            stress = crack.tip_stress(MODEL, MATERIAL, topo, u, cracks.tip[0], cracks.heading[0], RADIUS)
            s1 = float(crack.principal(stress)[0])
            assert s1 > 0
            scale = scale * 1.001 * float(MATERIAL.t0[0]) / s1
            top = max(top, scale)
            continue
        topo, cracks, free = grown, more, free[source]
        if done(np.asarray(cracks.tip[0])):
            break
    return topo, cracks, top


def _pulls(body, traction=1.0):
    """The plate's ends pulled apart by ``traction`` [Pa]."""
    def along(sign):
        return lambda s: np.stack([0 * s, sign * traction + 0 * s], axis=1)

    ends = ((1.0, 1.0), (0.0, -1.0))  # (y, direction of the pull)
    return [nmm_scene.edge_load(body, (0.0, y), (2.0, y), along(sign)) for y, sign in ends]


def _notched_plate():
    """The 2 m x 1 m plate with its notch (-0.05, 0.5) -> (2 H, 0.5), pulled at both ends by a
    unit traction, held against rigid motion only (at the far edge's nodes next to the
    notch's line: the loads balance, so those supports carry nothing); and its critical
    traction [Pa]."""
    spec = _specimen(2.0, 1.0, [((2.0, 4 * H), (0, 1)), ((2.0, 5 * H), (0,))], _pulls)
    topo, cracks, free = _notch(spec, (-0.05, 0.5), (2 * H, 0.5))
    solve, grow = _solver(spec)
    return spec, topo, cracks, free, solve, grow, _critical(solve, topo, free, cracks)


def test_a_notched_plate_cracks_straight_across_above_its_critical_load_only():
    spec, topo, cracks, free, solve, grow, critical = _notched_plate()
    # across but the last element (a one-element ligament is a hinge of the constant cover:
    # no static answer after it; the dynamic run below cuts it and releases the pieces)
    across = lambda tip: tip[0] >= 2.0 - H - 1e-9  # noqa: E731
    _, c, _ = _load_until_it_stops(solve, grow, topo, free, cracks, 0.9 * critical, across)
    assert int(c.count) == int(cracks.count)
    t, c, top = _load_until_it_stops(solve, grow, topo, free, cracks, 1.1 * critical, across, rising=True)
    assert top == 1.1 * critical  # it ran on under the load it started at
    assert float(c.tip[0, 0]) >= 2.0 - H - 1e-9
    grown = np.asarray(c.segments)[int(cracks.count):int(c.count)]
    assert np.all(np.abs(grown[:, :, 1] - 0.5) <= H)  # within one element of the notch's line
    assert np.all(np.asarray(c.mode)[int(cracks.count):int(c.count)] == crack.TENSION)
    assert not bool(t.overflow) and not bool(t.unsupported)
    assert solve._cache_size() == 1 and grow._cache_size() == 1


def test_a_notched_beam_in_three_point_bending_cracks_toward_the_load_point():
    """37 H long (the notch and the load at 18.5 H, between mesh lines), 1 m deep, on a pin
    and a roller; the notch 2 H up from the bottom's middle."""
    length, middle = 37 * H, 18.5 * H
    spec = _specimen(length, 1.0, [((0.0, 0.0), (0, 1)), ((length, 0.0), (1,))],
                     lambda body: [(np.array([[middle, 1.0]]), np.array([[0.0, -1.0]]))])
    topo, cracks, free = _notch(spec, (middle, -0.05), (middle, 2 * H))
    solve, grow = _solver(spec)
    critical = _critical(solve, topo, free, cracks)
    # load control: the crack stops where it enters the beam's compressed side, and runs on
    # as the load rises (to 2.08 of the critical, measured)
    t, c, _ = _load_until_it_stops(solve, grow, topo, free, cracks, 1.1 * critical,
                                   lambda tip: tip[1] >= 1.0 - H - 1e-9, rising=True)
    grown = np.asarray(c.segments)[int(cracks.count):int(c.count)]
    assert float(c.tip[0, 1]) >= 0.5  # up past mid-depth, toward the load
    assert np.all(np.abs(grown[:, :, 0] - middle) <= H)  # on the line to the load point
    assert np.all(np.asarray(c.mode)[int(cracks.count):int(c.count)] == crack.TENSION)
    assert not bool(t.overflow) and not bool(t.unsupported)


def _ramped_plate(spec, traction, rate, **options):
    """The notched plate's dynamic scene, its pull ``traction`` [Pa] ramped at ``rate`` [1/s]."""
    body = spec.body
    kwargs = dict(scheme=dynamics.AVERAGE_ACCELERATION, dt=1e-4, t_end=0.018, spare_patches=80,
                  spare_elements=80, cracks=[np.array([[-0.05, 0.5], [2 * H, 0.5]])], load_ramp=rate,
                  growth_rule=RULE)
    kwargs.update(options)
    material = kwargs.pop("material", MATERIAL.replace(rho=1000.0))
    return jaxfsi.make_solid_scene(
        "notched-plate", cover=body, model=MODEL, material=material,
        fixed=np.asarray(spec.free[:body.n_patches]) == 0, loads=_pulls(body, traction), **kwargs)


def test_a_ramped_pull_cracks_the_plate_across_inside_one_compiled_run():
    """The notched plate in a dynamic run (Newmark, rho 1000 kg/m^3: a wave crosses it in 1
    ms) under a pull ramped from 2 % of the critical traction to it in 10 ms (slow beside the
    plate's response, so nearly quasi-static), the crack growing inside the scan: no tip
    grows before the load reaches the critical one, and the first grows by 1.1 of it (one
    step's ramp is 1 %, and the response lags); the crack then runs across in tension within
    one element of the notch's line, the whole run one compiled function with every solve
    converged and the opening across the notch's mouth growing as the plate parts; released,
    its two pieces move apart as free bodies."""
    spec, _, _, _, _, _, critical = _notched_plate()
    base, t_critical = 0.02 * critical, 0.01
    rate = (critical / base - 1.0) / t_critical
    scene = _ramped_plate(spec, base, rate)
    run = jax.jit(lambda p: jaxfsi.rollout(scene, p, 180))
    state, record = run(scene.params)
    fs = state.solid.fracture
    factor = (1.0 + rate * float(fs.first_growth)) * base / critical
    assert 1.0 <= factor <= 1.1  # measured 1.039
    given, c = int(scene.solid.fracture.cracks.count), fs.cracks
    grown = np.asarray(c.segments)[given:int(c.count)]
    assert float(c.tip[0, 0]) == pytest.approx(2.0)  # across
    assert np.all(np.abs(grown[:, :, 1] - 0.5) <= H)  # measured 0.83 H
    assert np.all(np.asarray(c.mode)[given:int(c.count)] == crack.TENSION)
    assert bool(np.all(np.asarray(record.solid.info.converged))) and not bool(fs.topology.overflow)
    opening = np.asarray(record.solid.crack.opening[:, 0])
    first = int(np.argmax(np.asarray(record.solid.crack.events) > 0))
    # parted: measured 10.2 times the opening when the crack first grew
    assert np.all(np.isfinite(opening)) and opening[-1] > 5 * opening[first]
    assert run._cache_size() == 1
    final = (1.0 + rate * 180 * 1e-4) * base * spec.forces
    _pieces_move_apart_as_free_bodies(fs.topology, c, spec.load, final, spec.P)


def test_a_notch_in_compression_grows_in_shear_along_the_mohr_coulomb_plane():
    """A 1 m x 2 m plate squeezed between its ends (t0 far off: Mohr-Coulomb governs, C = 1
    MPa, phi = 50 deg), a notch into its left edge along the plane expected to fail, at
    45 deg + phi / 2 = 70 deg from the least compressive direction (x). The critical load is
    where the criterion's utilisation of the stress ahead reaches 1 (the stress scales with
    the load; the capacity does not, so found by bisection): at 0.9 of it nothing grows; at
    1.1 the crack grows in shear mode, each segment within 5 deg of the plane (measured
    within 1.9 deg: the cover's resolution is the stress field's, a segment's direction is
    the criterion's exactly). (The faces, closed by the compression, are not yet kept
    apart by contact: only the first events are asked for.)"""
    import math

    phi = math.radians(50.0)
    material = elastic.Material(E=1e9, nu=0.2, rho=1.0, t0=1e9, cohesion=1e6, phi=phi)

    def squeeze(body):
        def along(sign):
            return lambda s: np.stack([0 * s, sign + 0 * s], axis=1)

        ends = ((2.0, -1.0), (0.0, 1.0))
        return [nmm_scene.edge_load(body, (0.0, y), (1.0, y), along(sign)) for y, sign in ends]

    spec = _specimen(1.0, 2.0, [((1.0, 0.0), (0, 1)), ((1.0, 2.0), (0,))], squeeze)
    plane = 0.25 * math.pi + 0.5 * phi
    d = np.array([math.cos(plane), math.sin(plane)])
    topo, cracks, free = _notch(spec, np.array([0.0, 0.6]) - 0.05 * d, np.array([0.0, 0.6]) + 2 * H * d)
    solve, grow = _solver(spec, material)
    u, ok = solve(topo, free, 1.0)
    stress = crack.tip_stress(MODEL, material, topo, u, cracks.tip[0], cracks.heading[0], RADIUS)

    def utilisation(scale):
        failure = crack.criterion(scale * stress, crack.strength(material), cracks.heading[0])
        return float(failure.utilisation)

    low, high = 1.0, 1e9
    for _ in range(100):
        middle = math.sqrt(low * high)
        low, high = (middle, high) if utilisation(middle) < 1 else (low, middle)
    given = int(cracks.count)
    _, c, _ = _load_until_it_stops(solve, grow, topo, free, cracks, 0.9 * high, lambda tip: False, events=6)
    assert int(c.count) == given
    _, c, _ = _load_until_it_stops(solve, grow, topo, free, cracks, 1.1 * high, lambda tip: False, events=6)
    grown = np.asarray(c.segments)[given:int(c.count)]
    assert len(grown) == 6 and np.all(np.asarray(c.mode)[given:int(c.count)] == crack.SHEAR)
    angles = np.degrees(np.arctan2(grown[:, 1, 1] - grown[:, 0, 1], grown[:, 1, 0] - grown[:, 0, 0]))
    assert np.all(np.abs(angles - math.degrees(plane)) <= 5.0)


def _pieces_move_apart_as_free_bodies(topo, cracks, load, forces, P):
    """The cracked plate, released from its supports under the same pull (Newmark): each
    piece's momentum grows by exactly its load times the elapsed time (none passes across
    the crack), so the two pieces move apart as free bodies."""
    used = np.asarray(topo.patch_node) >= 0
    free = jnp.asarray(np.repeat(used[:, None], 2, axis=1), float)
    f = elastic.nodal_force(MODEL, topology.relocate(topo, load), forces, P)
    dt = 1e-5
    scheme = dynamics.AVERAGE_ACCELERATION

    @jax.jit
    def run(state):
        def step(state, _):
            D = Discretisation(MODEL, topo.points, topo.element_patches, free)
            state, info = dynamics.newmark_step(D, scheme, MATERIAL, f, state, dt, dynamics.SolverOptions())
            return state, (state.v, info.converged)

        return jax.lax.scan(step, state, None, length=20)[1]

    zero = jnp.zeros((P, 2))
    v, ok = run(dynamics.Motion(zero, zero, zero))
    assert bool(np.all(np.asarray(ok)))
    # each element's side of the crack path, by its points' mean position
    Q = topo.points
    corner = np.asarray(topo.nodes)[np.asarray(topo.triangles)[np.maximum(np.asarray(topo.element_triangle)[
        np.asarray(Q.element)], 0), 0]]
    x = np.asarray(Q.rel[:, 0]) + corner
    w = np.asarray(Q.weight)
    path = np.asarray(cracks.segments)[:int(cracks.count)].reshape(-1, 2)
    order = np.argsort(path[:, 0])
    slot = np.asarray(Q.element)
    centre = np.stack([np.bincount(slot, w * x[:, k], minlength=int(slot.max()) + 1) for k in range(2)], 1)
    area = np.bincount(slot, w, minlength=int(slot.max()) + 1)
    y_path = np.interp(centre[:, 0] / np.maximum(area, 1e-300), path[order, 0], path[order, 1])
    above = (centre[:, 1] / np.maximum(area, 1e-300) > y_path)[slot]
    velocity = np.asarray(jax.vmap(lambda vv: elastic.displacement(MODEL, Q, vv))(v))  # (steps, n, 2)
    momentum = {side: np.sum((w * MATERIAL.rho[0] * (above == side))[None, :, None] * velocity, axis=1)
                for side in (True, False)}
    pull = float(np.sum(np.abs(np.asarray(forces)[:, 1]))) / 2  # each end's load [N/m]
    for side, sign in ((True, 1.0), (False, -1.0)):
        gained = momentum[side][-1] - momentum[side][0]  # over 19 steps
        np.testing.assert_allclose(gained, [0.0, sign * pull * 19 * dt], rtol=1e-6, atol=1e-9 * pull * dt)


def test_bad_cracks_and_capacities_are_refused_before_any_step():
    """A crack outside the body, spare capacity too small for the initial cracks, cracks in
    a static scene or without a strength: a clear error when the scene is built; a run whose
    cracks outgrow the spare capacity stops with a CapacityError naming it."""
    from jaxfsi.errors import CapacityError

    spec = _specimen(2.0, 1.0, [((2.0, 4 * H), (0, 1)), ((2.0, 5 * H), (0,))], _pulls)
    with pytest.raises(ValueError, match="outside the body"):
        _ramped_plate(spec, 1e5, 0.0, cracks=[np.array([[-1.0, 0.5], [-0.5, 0.5]])])
    with pytest.raises(CapacityError, match="spare_elements"):
        _ramped_plate(spec, 1e5, 0.0, spare_elements=1)
    with pytest.raises(ValueError, match="dynamic"):
        _ramped_plate(spec, 1e5, 0.0, scheme=None)
    with pytest.raises(ValueError, match="strength"):
        _ramped_plate(spec, 1e5, 0.0, material=elastic.Material(E=1e9, nu=0.2, rho=1000.0))
    with pytest.raises(ValueError, match="load_ramp"):
        _ramped_plate(spec, 1e5, -1.0)
    with pytest.raises(ValueError, match="radius"):
        fracturing.GrowthRule(0.0, 1.0, 1e-9)
    scene = _ramped_plate(spec, 5e6, 0.0, spare_elements=6, t_end=0.002)  # 5 x critical at once
    with pytest.raises(CapacityError, match="spare_elements=6"):
        jaxfsi.simulate(scene, progress=False)


def test_the_gradient_through_a_cracking_run_matches_central_differences():
    """The mouth opening after 40 steps of the ramped plate (pulled from half its critical
    load, reaching it at 2 ms: the crack grows from step 21 on), its grown faces cohesive
    (G_f = 100 J/m^2: w_c = 0.2 mm), against E and t0: jax.grad through the run, its growth
    events, system rebuilds and the cohesion, against central differences (step 1e-6 of
    the value, which moves no event: the event steps compared) to 1e-5 (they agree to
    1e-9 in E, 4e-7 in t0). t0 enters through the cohesion (when an event happens, the
    gradient ignores: the README says so)."""
    from jaxfsi import params as params_mod

    spec, _, _, _, _, _, critical = _notched_plate()
    base = 0.5 * critical
    scene = _ramped_plate(spec, base, (critical / base - 1.0) / 0.002,
                          contact=contact.ContactRule(fracture_energy=100.0))

    def opening(p):
        _, record = jaxfsi.rollout(scene, p, 40)
        return record.solid.crack.opening[-1, 0], record.solid.crack.events

    run = jax.jit(opening)
    _, events = run(scene.params)
    assert np.sum(np.asarray(events)) >= 3
    grad = jax.jit(jax.grad(lambda p: opening(p)[0]))(scene.params)
    for name in ("E", "t0"):
        value = float(params_mod.get(scene.params, name)[0])
        h = 1e-6 * value
        moved = [run(params_mod.replace(scene.params, name, value + s * h)) for s in (1, -1)]
        (up, e_up), (down, e_down) = moved
        assert np.array_equal(np.asarray(e_up), np.asarray(events))
        assert np.array_equal(np.asarray(e_down), np.asarray(events))
        fd = (float(up) - float(down)) / (2 * h)  # central differences, the events' record kept
        g = float(params_mod.get(grad, name)[0])
        assert fd != 0.0 and np.isfinite(g)
        assert abs(g - fd) <= 1e-5 * abs(fd)
