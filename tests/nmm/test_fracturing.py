"""A solid whose cracks grow inside the compiled step (:mod:`jaxfsi.nmm.fracturing`): the
notched plate of ``test_crack.py`` in a dynamic run under a ramped pull cracks across in
tension inside one compiled run and, released, its two pieces move apart as free bodies;
bad cracks and capacities are refused before any step; the gradient through a cracking
run (its growth events, system rebuilds and cohesive faces) matches central
differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import MATERIAL, MODEL, RULE, H, notched_plate, pulls, specimen

import jaxfsi
from jaxfsi.nmm import contact, crack, dynamics, elastic, fracturing, topology
from jaxfsi.nmm.discretisation import Discretisation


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
        fixed=np.asarray(spec.free[:body.n_patches]) == 0, loads=pulls(body, traction), **kwargs)


def test_a_ramped_pull_cracks_the_plate_across_inside_one_compiled_run():
    """The notched plate in a dynamic run (Newmark, rho 1000 kg/m^3: a wave crosses it in 1
    ms) under a pull ramped from 2 % of the critical traction to it in 10 ms (slow beside the
    plate's response, so nearly quasi-static), the crack growing inside the scan: no tip
    grows before the load reaches the critical one, and the first grows by 1.1 of it (one
    step's ramp is 1 %, and the response lags); the crack then runs across in tension within
    one element of the notch's line, the whole run one compiled function with every solve
    converged and the opening across the notch's mouth growing as the plate parts; released,
    its two pieces move apart as free bodies."""
    spec, _, _, _, _, _, critical = notched_plate()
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

    spec = specimen(2.0, 1.0, [((2.0, 4 * H), (0, 1)), ((2.0, 5 * H), (0,))], pulls)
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

    spec, _, _, _, _, _, critical = notched_plate()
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
