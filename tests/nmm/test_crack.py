"""A crack in the NMM solid (:mod:`jaxfsi.nmm.crack`). The Mohr-Coulomb criterion with a
tension cut-off: principal stresses against an eigen-solver, the failure loads of
uniaxial tension, uniaxial compression and pure shear against their closed forms, the
crack directions, finite gradients at a hydrostatic state, and bad strengths refused; a
growth step across one triangle, a crack's fixed capacity.

Cracks growing quasi-statically: static solves on the topology in arrays under a fixed
load, a growth call between them, until the crack stops or runs through; the critical load
is the one at which the stress ahead of the notch reaches t0 (by linearity from one
solve). A notched plate in uniaxial tension: nothing grows at 0.9 of it; at 1.1 the crack
runs straight across, within one element of the notch's line, in tension, the solve and
the growth step compiling once whatever the crack does. A notched beam in three-point
bending: the crack runs from the notch toward the load point. A notch in compression grows
in shear along the Mohr-Coulomb plane. (The same plate cracking in a dynamic run:
``test_fracturing.py``.)"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import MATERIAL, MODEL, RADIUS, H, critical_load, notch, notched_plate, solver, specimen

from jaxfsi.nmm import crack, elastic
from jaxfsi.nmm import scene as nmm_scene
from jaxfsi.nmm.model import SolidModel


def _strength(t0, cohesion, phi_deg):
    material = elastic.Material(E=1e9, nu=0.2, rho=1.0, t0=t0, cohesion=cohesion, phi=math.radians(phi_deg))
    return crack.strength(material)


# the paper's Koyna concrete: t0 = 3 MPa, C = 10 MPa, phi = 50 deg
KOYNA = _strength(3e6, 10e6, 50.0)


def _stress(sxx, syy, sxy):
    return jnp.array([[sxx, sxy], [sxy, syy]], jnp.float64)


def _angle_deg(v):
    """Angle of a direction in [0, 180) degrees (a line, not an arrow)."""
    return math.degrees(math.atan2(float(v[1]), float(v[0]))) % 180.0


def test_principal_stresses_match_an_eigen_solver():
    rng = np.random.default_rng(0)
    sym = rng.normal(size=(64, 2, 2))
    sym = sym + np.swapaxes(sym, 1, 2)
    s1, s2, n1 = crack.principal(jnp.asarray(sym))
    values, vectors = np.linalg.eigh(sym)
    np.testing.assert_allclose(s1, values[:, 1], rtol=1e-12)
    np.testing.assert_allclose(s2, values[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(np.asarray(n1) * vectors[:, :, 1], axis=1)), 1.0, rtol=1e-10)


def test_uniaxial_tension_fails_at_t0_and_opens_normal_to_the_load():
    up = jnp.array([0.0, 1.0])
    below = crack.criterion(_stress(0.9 * 3e6, 0.0, 0.0), KOYNA, up)
    above = crack.criterion(_stress(1.1 * 3e6, 0.0, 0.0), KOYNA, up)
    assert int(below.mode) == crack.INTACT and float(below.utilisation) == pytest.approx(0.9)
    assert int(above.mode) == crack.TENSION
    np.testing.assert_allclose(above.direction, [0.0, 1.0], atol=1e-12)  # across the load, toward prefer


def test_uniaxial_compression_fails_in_shear_at_the_mohr_coulomb_load_on_its_plane():
    """q_c = 2 C cos(phi) / (1 - sin(phi)), the plane at 45 deg + phi / 2 from the least
    compressive direction (here x): 20 deg off the load axis for phi = 50 deg."""
    phi = math.radians(50.0)
    q_c = 2 * 10e6 * math.cos(phi) / (1 - math.sin(phi))
    prefer = jnp.array([1.0, 1.0])
    below = crack.criterion(_stress(0.0, -0.99 * q_c, 0.0), KOYNA, prefer)
    above = crack.criterion(_stress(0.0, -1.01 * q_c, 0.0), KOYNA, prefer)
    at = crack.criterion(_stress(0.0, -q_c, 0.0), KOYNA, prefer)
    assert float(at.utilisation) == pytest.approx(1.0, rel=1e-12)
    assert int(below.mode) == crack.INTACT and int(above.mode) == crack.SHEAR
    assert _angle_deg(above.direction) == pytest.approx(45.0 + 25.0, abs=1e-9)  # the plane nearer prefer
    other = crack.criterion(_stress(0.0, -1.01 * q_c, 0.0), KOYNA, jnp.array([-1.0, 1.0]))
    assert _angle_deg(other.direction) == pytest.approx(180.0 - 70.0, abs=1e-9)  # its conjugate


def test_pure_shear_reaches_the_tension_cut_off_first():
    """tau on x-y: s1 = tau along 45 deg; tension at tau = t0 (3 MPa) before Mohr-Coulomb's
    tau = C cos(phi) (6.4 MPa); the crack runs at 135 deg, across s1."""
    at = crack.criterion(_stress(0.0, 0.0, 1.01 * 3e6), KOYNA, jnp.array([-1.0, 1.0]))
    assert int(at.mode) == crack.TENSION
    assert _angle_deg(at.direction) == pytest.approx(135.0, abs=1e-9)
    no_cut_off = _strength(1e9, 10e6, 50.0)  # shear then governs
    tau_c = 10e6 * math.cos(math.radians(50.0))
    modes = [int(crack.criterion(_stress(0.0, 0.0, f * tau_c), no_cut_off, jnp.ones(2)).mode)
             for f in (0.99, 1.01)]
    assert modes == [crack.INTACT, crack.SHEAR]


def test_a_hydrostatic_state_has_finite_gradients_and_fails_only_in_tension():
    def utilisation(p):
        return crack.criterion(_stress(p, p, 0.0), KOYNA, jnp.array([1.0, 0.0])).utilisation

    for p in (-5e6, 0.0, 4e6):
        g = jax.grad(utilisation)(jnp.float64(p))
        assert np.isfinite(float(g))
    assert int(crack.criterion(_stress(-5e7, -5e7, 0.0), KOYNA, jnp.ones(2)).mode) == crack.INTACT
    assert int(crack.criterion(_stress(4e6, 4e6, 0.0), KOYNA, jnp.ones(2)).mode) == crack.TENSION
    def direction(s):
        return crack.criterion(s, KOYNA, jnp.ones(2)).direction

    assert np.all(np.isfinite(np.asarray(jax.jacobian(direction)(_stress(4e6, 4e6, 0.0)))))


@pytest.mark.parametrize("t0, cohesion, phi, match", [
    (0.0, 1e7, 50.0, "t0"), (3e6, -1.0, 50.0, "cohesion"), (3e6, 1e7, 90.0, "friction angle"),
    (3e6, 1e7, -1.0, "friction angle"), (np.inf, 1e7, 50.0, "t0")])
def test_bad_strengths_are_refused(t0, cohesion, phi, match):
    with pytest.raises(ValueError, match=match):
        _strength(t0, cohesion, phi)


def test_a_growth_step_crosses_one_triangle_to_its_far_edge():
    """A tip on the left edge of a structured mesh (right triangles of side 1, split along
    the rising diagonal): eastward at y = 0.25 it crosses the lower triangle of the first
    square and leaves it on the diagonal at x = 0.25; at 45 deg through a vertex it leaves at
    the vertex; westward it leaves the mesh."""
    from jaxfsi.nmm import cover

    mesh = cover.structured_mesh((0.0, 0.0), (3.0, 2.0), 1.0)
    nodes, tri = jnp.asarray(mesh.nodes), jnp.asarray(mesh.triangles)
    east = crack.exit_point(nodes, tri, jnp.array([0.0, 0.25]), jnp.array([1.0, 0.0]), 1e-9)
    assert bool(east.found)
    np.testing.assert_allclose(east.point, [0.25, 0.25], atol=1e-12)
    corners = np.asarray(mesh.nodes)[np.asarray(mesh.triangles)[int(east.triangle)]]
    assert np.all(corners[:, 0] <= 1.0) and np.all(corners[:, 1] <= 1.0)  # the first square's
    again = crack.exit_point(nodes, tri, east.point, jnp.array([1.0, 0.0]), 1e-9)
    np.testing.assert_allclose(again.point, [1.0, 0.25], atol=1e-12)  # the next one: to the square's edge
    rising = jnp.array([1.0, 1.0]) / math.sqrt(2)
    diagonal = crack.exit_point(nodes, tri, jnp.array([1.0, 0.0]), rising, 1e-9)
    assert bool(diagonal.found)
    np.testing.assert_allclose(diagonal.point, [2.0, 1.0], atol=1e-12)  # along an edge, to its vertex
    west = crack.exit_point(nodes, tri, jnp.array([0.0, 0.25]), jnp.array([-1.0, 0.0]), 1e-9)
    assert not bool(west.found)


def test_a_crack_grows_in_its_fixed_capacity_and_reports_an_overflow():
    from jaxfsi.errors import CapacityError
    from jaxfsi.nmm import crack

    cracks = crack.from_polylines([[(0.0, 0.5), (0.25, 0.5)]], capacity=3)
    step = jax.jit(crack.extend)
    cracks = step(cracks, 0, jnp.array([0.5, 0.5]), crack.TENSION)
    cracks = step(cracks, 0, jnp.array([0.5, 0.75]), crack.SHEAR)
    assert int(cracks.count) == 3 and not bool(cracks.overflow)
    np.testing.assert_allclose(cracks.tip[0], [0.5, 0.75])
    np.testing.assert_allclose(cracks.heading[0], [0.0, 1.0])
    total, tension = crack.lengths(cracks)
    assert float(total) == pytest.approx(0.75) and float(tension) == pytest.approx(0.5)
    held = step(cracks, 0, jnp.array([0.5, 1.0]), crack.TENSION, False)  # no event: no overflow
    assert not bool(held.overflow)
    full = step(cracks, 0, jnp.array([0.5, 1.0]), crack.TENSION)
    assert bool(full.overflow) and int(full.count) == 3
    np.testing.assert_allclose(full.tip[0], [0.5, 0.75])  # unchanged
    with pytest.raises(CapacityError, match="crack_capacity=3"):
        crack.check(full)
    with pytest.raises(ValueError, match="capacity"):
        crack.from_polylines([[(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)]], capacity=1)
    with pytest.raises(ValueError, match="zero-length"):
        crack.from_polylines([[(0.0, 0.0), (0.0, 0.0)]], capacity=4)


def test_a_tip_under_tension_above_t0_crosses_one_element_a_call_straight_ahead():
    """A crack into a strip at y = 0.5 (cut in the step), a uniform strain e_yy (constant
    covers, nu = 0: sigma_yy = E e_yy): at 0.9 t0 nothing grows; at 1.1 t0 each call
    moves the tip across one element along y = 0.5, in tension, onto the next edge."""
    from jaxfsi.nmm import cover, crack, elastic, topology

    mesh = cover.structured_mesh((0.0, 0.0), (4.0, 2.0), 1.0)
    body = cover.build_cover(mesh, np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]]))
    model = SolidModel(order=0, plane="stress")
    material = elastic.Material(E=1.0, nu=0.0, rho=1.0, t0=1.0, cohesion=10.0, phi=math.radians(30.0))
    topo = topology.from_cover(body, model.degree, spare_elements=8, spare_patches=8)
    mouth, tip = jnp.array([-0.5, 0.5]), jnp.array([0.5, 0.5])
    first = int(np.nonzero(np.all(np.isin(mesh.triangles[body.element_triangle],
                                          [0, 6, 5]), axis=1))[0][0])  # (0, 0), (1, 1), (0, 1)
    topo, _ = topology.apply_cut(topo, first, mouth, tip)
    cracks = crack.from_polylines([np.array([mouth, tip])], capacity=8)
    nodes_of = np.asarray(topo.patch_node)
    node_y = np.where(nodes_of >= 0, mesh.nodes[np.maximum(nodes_of, 0), 1], 0.0)
    def grow(topo, cracks, u):
        return crack.grow(model, material, topo, cracks, u, 1e-9, 0.75, 0.75)

    step = jax.jit(grow)
    for factor, expect in ((0.9, [[0.5, 0.5]]), (1.1, [[1.0, 0.5], [1.5, 0.5], [2.0, 0.5]])):
        u = jnp.stack([0 * node_y, factor * node_y], axis=1)
        t, c = topo, cracks
        for point in expect:
            t, c, u, _, grew = step(t, c, u)
            np.testing.assert_allclose(c.tip[0], point if factor > 1 else expect[0], atol=1e-12)
        assert bool(grew[0]) == (factor > 1)
    assert not bool(t.overflow) and not bool(t.unsupported) and int(c.count) == 4
    assert np.all(np.asarray(c.mode)[1:4] == crack.TENSION)


@pytest.mark.parametrize("tilt_deg", [5.0, -12.0, 30.0])
def test_a_tension_crack_inclined_to_a_uniaxial_load_turns_back_toward_normal_to_it(tilt_deg):
    """sigma_yy = t0 uniaxial; a crack heading at ``tilt`` from the x-axis kinks by
    theta = -atan(2 tan(tilt)) / 2 (the principal axes of its tip's stress with the component
    along the crack taken out): back onto the line normal to the load but for |tilt|^3 (so a
    path converges onto it within a few segments). A mode-I tip (no shear on its line) and
    one closed by compression run on straight whatever the stress along the crack."""
    tilt = math.radians(tilt_deg)
    heading = jnp.array([math.cos(tilt), math.sin(tilt)])
    stress = _stress(0.0, 1.01 * 3e6, 0.0)
    theta = float(crack.kink_angle(stress, heading))
    assert theta == pytest.approx(-0.5 * math.atan(2.0 * math.tan(tilt)), abs=1e-12)
    assert abs(tilt + theta) <= abs(tilt) ** 3
    at = crack.criterion(stress, KOYNA, heading)
    assert int(at.mode) == crack.TENSION
    assert abs(math.atan2(float(at.direction[1]), float(at.direction[0]))) <= abs(tilt) ** 3
    east = jnp.array([1.0, 0.0])
    for along in (-5e6, 0.0, 8e6):  # the T-stress
        assert float(crack.kink_angle(_stress(along, 2e6, 0.0), east)) == 0.0
    assert float(crack.kink_angle(_stress(1e6, -2e6, 0.5e6), east)) == 0.0  # closed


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


def test_a_notched_plate_cracks_straight_across_above_its_critical_load_only():
    spec, topo, cracks, free, solve, grow, critical = notched_plate()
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
    spec = specimen(length, 1.0, [((0.0, 0.0), (0, 1)), ((length, 0.0), (1,))],
                     lambda body: [(np.array([[middle, 1.0]]), np.array([[0.0, -1.0]]))])
    topo, cracks, free = notch(spec, (middle, -0.05), (middle, 2 * H))
    solve, grow = solver(spec)
    critical = critical_load(solve, topo, free, cracks)
    # load control: the crack stops where it enters the beam's compressed side, and runs on
    # as the load rises (to 2.08 of the critical, measured)
    t, c, _ = _load_until_it_stops(solve, grow, topo, free, cracks, 1.1 * critical,
                                   lambda tip: tip[1] >= 1.0 - H - 1e-9, rising=True)
    grown = np.asarray(c.segments)[int(cracks.count):int(c.count)]
    assert float(c.tip[0, 1]) >= 0.5  # up past mid-depth, toward the load
    assert np.all(np.abs(grown[:, :, 0] - middle) <= H)  # on the line to the load point
    assert np.all(np.asarray(c.mode)[int(cracks.count):int(c.count)] == crack.TENSION)
    assert not bool(t.overflow) and not bool(t.unsupported)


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

    spec = specimen(1.0, 2.0, [((1.0, 0.0), (0, 1)), ((1.0, 2.0), (0,))], squeeze)
    plane = 0.25 * math.pi + 0.5 * phi
    d = np.array([math.cos(plane), math.sin(plane)])
    topo, cracks, free = notch(spec, np.array([0.0, 0.6]) - 0.05 * d, np.array([0.0, 0.6]) + 2 * H * d)
    solve, grow = solver(spec, material)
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
