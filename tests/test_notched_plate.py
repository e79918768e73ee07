"""A notched plate in uniaxial tension (pulled at both ends, held against rigid motion
only), quasi-static (issue 6): static solves on the
topology in arrays, a growth call between them. Below the critical load (0.9 of it: the
load at which the element ahead of the notch reaches t0, by linearity from one solve)
nothing grows; above it (1.1) the crack runs straight across, within one element of the
notch's line, in tension, and the solve and the growth step compile once whatever the
crack does."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.nmm import cover, crack, dynamics, elastic, fracture, growth, topology
from jaxfsi.nmm import run as nmm_run

H = 1.0 / 9.0  # mesh lines on the plate's edges, none on the notch's line y = 0.5
# the tip stress's averaging radius: at 2 H and 3 H the path drifts two elements off the line
# by the far edge (the mesh's diagonals bias each step and an edge crack's straight path is
# unstable in tension, T > 0); at 4 H it stays within 0.8 of one
RADIUS = 4 * H


def _plate():
    mesh = cover.structured_mesh((0.0, 0.0), (2.0, 1.0), H)
    body = cover.build_cover(mesh, np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]))
    model = elastic.SolidModel(order=0, plane="stress")
    material = elastic.Material(E=1.0e9, nu=0.2, rho=1.0)
    spare = 80
    topo = topology.from_cover(body, model.degree, spare_elements=spare, spare_patches=spare)
    P = body.n_patches + spare
    # pulled at both ends; held only against rigid motion, at the far edge's nodes next to the
    # notch's line (the loads balance, so these supports carry nothing and the plate is free)
    node = body.mesh.nodes[body.patch_node]
    fixed = np.zeros((P, 2), bool)
    for y, axes in ((4 * H, (0, 1)), (5 * H, (0,))):
        fixed[np.argmin(np.linalg.norm(node - [2.0, y], axis=1)), list(axes)] = True
    free = jnp.asarray(np.where(np.arange(P)[:, None] < body.n_patches, ~fixed, False), float)
    def traction(sign):
        return lambda s: np.stack([0 * s, sign + 0 * s], axis=1)

    pull = [nmm_run.edge_load(body, (0.0, y), (2.0, y), traction(sign))
            for y, sign in ((1.0, 1.0), (0.0, -1.0))]
    x = np.concatenate([p for p, _ in pull])
    f = np.concatenate([q for _, q in pull])
    load = elastic.probe(body, x)
    return body, model, material, topo, free, load, jnp.asarray(f), P


def _notch(body, topo):
    """The notch from outside the plate to (2 H, 0.5), on a vertical mesh line, cut in the
    step through the four triangles it crosses."""
    mouth, tip = jnp.array([-0.05, 0.5]), jnp.array([2 * H, 0.5])
    for e in body.locate(np.array([[f * H, 0.5] for f in (0.25, 0.75, 1.25, 1.75)])):
        topo, _ = topology.apply_cut(topo, int(e), mouth, tip)
    return topo, crack.from_polylines([np.array([mouth, tip])], capacity=64)


def test_a_notched_plate_cracks_straight_across_above_its_critical_load_only():
    body, model, material, topo, free, load, forces, P = _plate()
    topo, cracks = _notch(body, topo)
    strength = fracture.check_strength(1.0e6, 1.0e8, 30.0)
    options = dynamics.SolverOptions(rtol=1e-10)

    @jax.jit
    def solve(topo, free, scale):
        points = eqx.tree_at(lambda p: p.patches, load, topo.element_patches[load.element])
        f = elastic.nodal_force(model, points, scale * forces, P)
        u, info = dynamics.static_solve(model, material, topo.points, topo.element_patches, free, f,
                                        jnp.zeros((P, 2)), options)
        return u, info.converged

    @jax.jit
    def grow(topo, cracks, u):
        return growth.grow(model, material, strength, topo, cracks, u, 1e-9, RADIUS)

    u, ok = solve(topo, free, 1.0)
    assert bool(ok)
    stress = growth.tip_stress(model, material, topo, u, cracks.tip[0], cracks.heading[0], RADIUS)
    s1 = float(fracture.principal(stress)[0])
    critical = strength.t0 / s1  # the traction [Pa] at which the stress ahead of the tip reaches t0
    for factor in (0.9, 1.1):
        t, c, fr = topo, cracks, free
        for _ in range(40):
            u, ok = solve(t, fr, factor * critical)
            assert bool(ok)
            t, c, u, source, grew = grow(t, c, u)
            fr = fr[source]
            if not bool(grew[0]) or float(c.tip[0, 0]) >= 2.0 - 1e-9:
                break  # stopped, or across: the plate is in two pieces (no static answer for the top one)
        if factor < 1:
            assert int(c.count) == int(cracks.count)
        else:
            assert float(c.tip[0, 0]) == pytest.approx(2.0)  # across
            grown = np.asarray(c.segments)[int(cracks.count):int(c.count)]
            assert np.all(np.abs(grown[:, :, 1] - 0.5) <= H)  # within one element of the notch's line
            assert np.all(np.asarray(c.mode)[int(cracks.count):int(c.count)] == fracture.TENSION)
    assert not bool(t.overflow) and not bool(t.unsupported)
    assert solve._cache_size() == 1 and grow._cache_size() == 1
    _pieces_move_apart_as_rigid_bodies(model, material, t, c, load, factor * critical * forces, P)


def _pieces_move_apart_as_rigid_bodies(model, material, topo, cracks, load, forces, P):
    """The cracked plate, released from its supports under the same pull (Newmark): each
    piece's momentum grows by exactly its load times the elapsed time (none passes across
    the crack), so the two pieces move apart as free bodies."""
    used = np.asarray(topo.patch_node) >= 0
    free = jnp.asarray(np.repeat(used[:, None], 2, axis=1), float)
    points = eqx.tree_at(lambda p: p.patches, load, topo.element_patches[load.element])
    f = elastic.nodal_force(model, points, forces, P)
    dt = 1e-5
    scheme = dynamics.AVERAGE_ACCELERATION

    @jax.jit
    def run(state):
        def step(state, _):
            state, info = dynamics.newmark_step(model, scheme, material, topo.points, topo.element_patches,
                                                free, f, state, dt, dynamics.SolverOptions(), None)
            return state, (state.v, info.converged)

        return jax.lax.scan(step, state, None, length=20)[1]

    zero = jnp.zeros((P, 2))
    v, ok = run(dynamics.SolidState(zero, zero, zero))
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
    velocity = np.asarray(jax.vmap(lambda vv: elastic.displacement(model, Q, vv))(v))  # (steps, n, 2)
    momentum = {side: np.sum((w * material.rho[0] * (above == side))[None, :, None] * velocity, axis=1)
                for side in (True, False)}
    pull = float(np.sum(np.abs(np.asarray(forces)[:, 1]))) / 2  # each end's load [N/m]
    for side, sign in ((True, 1.0), (False, -1.0)):
        gained = momentum[side][-1] - momentum[side][0]  # over 19 steps
        np.testing.assert_allclose(gained, [0.0, sign * pull * 19 * dt], rtol=1e-6, atol=1e-9 * pull * dt)
