"""Fluid in an opening crack: a block hangs in a tank of water from a
rigid support along its top; a crack right through it cuts its lower part free, which
falls away (steel, heavy enough to fall although its top face is dry while the crack is
closed). Once the crack has opened wider than the particle spacing its faces get virtual
particles: the water runs into the gap, stays out of both pieces and pushes the faces
apart with its hydrostatic pressure (time-averaged: the falling block sends pressure waves
of +-30 kPa through the weakly compressible water, against 2.5 kPa at the crack's depth).
"""

import numpy as np
import pytest

import jaxfsi
from jaxfsi.scenes.hanging_block import BLOCK, CRACK, PROBES, TANK

DX = 0.02
(_, DEPTH, _), (X0, X1, Y0, Y1) = TANK, BLOCK
G, RHO_W = 9.81, 1000.0


@pytest.fixture(scope="module")
def fall():
    scene = jaxfsi.scenes.hanging_block(dx=DX)
    return scene, jaxfsi.simulate(scene, progress=False)


def _faces(scene):
    """Masks of the crack-face rows (among the virtual rows' last n_faces) on the upper
    piece (piece 0, left of the crack's direction +x) and on the falling block."""
    iface = scene.interface
    upper = (np.arange(iface.n_faces) // iface.per_face) % 2 == 0
    return upper, ~upper


def test_the_crack_faces_act_once_the_crack_is_open_wider_than_the_spacing(fall):
    """At every saved frame each pair of crack-face particles at one point of the crack
    (the two faces' rows) acts, with its share of the chord, exactly where the faces there
    are farther apart across the crack than the spacing."""
    scene, result = fall
    n, m = scene.interface.n_faces, scene.interface.per_face
    start = result.solid_frames[0][2][0][-n:].reshape(-1, 2, m, 2)[:, 0]  # (slots, m, 2): piece 0's face
    on_crack = np.isclose(start[..., 1], CRACK)  # the cut chords' rows
    repeat = np.zeros_like(on_crack)  # a chord's rows past ceil(length / dx) repeat its last point, inert
    repeat[:, 1:] = np.all(np.isclose(start[:, 1:], start[:, :-1]), axis=-1)
    on_crack &= ~repeat
    assert on_crack.sum() >= (X1 - X0) / DX  # one pair a spacing at least
    opened = 0
    for _, _, (x, _, _, size) in result.solid_frames:
        x, size = x[-n:].reshape(-1, 2, m, 2), size[-n:].reshape(-1, 2, m)
        opening = x[:, 0, :, 1] - x[:, 1, :, 1]  # upper face less lower: the normal jump [m]
        acting = size[:, 0] > 0
        assert np.array_equal(acting, size[:, 1] > 0)
        assert np.array_equal(acting[on_crack], (opening > DX)[on_crack]) and not acting[~on_crack].any()
        opened += acting.any()
    assert 0 < opened < len(result.solid_frames) - 1  # closed at first, open later
    assert result.summary["metrics"]["n_recompiles"] == 0


def test_water_fills_the_gap_stays_out_of_the_pieces_and_pushes_the_faces_apart(fall):
    scene, result = fall
    m = result.summary["metrics"]
    assert result.summary["finite"] and m["solid_intrusions"] == 0
    # and directly: no particle inside either piece at any saved frame (the block moves as
    # a rigid body, its probes on its middle line giving its translation and rotation)
    (xc, xl, xr), yc = PROBES.values(), 0.5 * (Y0 + CRACK)
    for t, x, _, active in result.frames:
        x = x[active]
        step = int(round(t / result.summary["dt_s"]))  # the frame's step (the last chunk may be short)
        u = result.records["solid_probes"][step - 1] if step else np.zeros((3, 2))
        angle = (u[2, 1] - u[1, 1]) / (xr - xl)
        d = x - np.array([xc, yc]) - u[0]
        local = np.stack([d[:, 0] + angle * d[:, 1], d[:, 1] - angle * d[:, 0]], axis=1)  # R(-angle) d
        e = 0.1 * DX  # margin
        block = local + np.array([xc, yc])  # in the block's own frame
        for (a, b, c, top), y in (((X0, X1, CRACK, Y1), x), ((X0, X1, Y0, CRACK), block)):
            inside = (y[:, 0] > a + e) & (y[:, 0] < b - e) & (y[:, 1] > c + e) & (y[:, 1] < top - e)
            assert not inside.any(), (t, y[inside])
    _, x, _, active = result.frames[-1]
    x = x[active]
    gap = -result.records["solid_probes"][-1, 0, 1]  # the block's centre's fall
    inside = (x[:, 0] > X0) & (x[:, 0] < X1) & (x[:, 1] < CRACK) & (x[:, 1] > CRACK - gap)
    assert inside.sum() * DX**2 >= 0.5 * (X1 - X0) * gap  # at least half the gap is water
    # the faces' time-mean pressure after the water came in against rho g at the crack's depth
    upper, lower = _faces(scene)
    n = scene.interface.n_faces
    load = result.records["virtual_load"][:, -n:]
    t = result.records["t"]
    late = t > t[np.argmax(np.any(load != 0, axis=(1, 2)))] + 0.01
    length = X1 - X0  # both faces act along the whole gap by then
    sizes = np.array([f[2][3][-n:] for f in result.solid_frames[1:]])
    for face in (upper, lower):
        assert np.allclose(sizes[-5:, face].sum(axis=1), length)
    p_upper = np.mean(load[late][:, upper, 1].sum(axis=1)) / length  # pushed up [Pa]
    p_lower = -np.mean(load[late][:, lower, 1].sum(axis=1)) / length  # pushed down
    hydrostatic = RHO_W * G * (DEPTH - CRACK)
    print(f"face pressure: upper {p_upper:.0f} Pa, lower {p_lower:.0f} Pa, rho g depth {hydrostatic:.0f} Pa")
    assert p_upper == pytest.approx(hydrostatic, rel=0.2)
    assert p_lower == pytest.approx(hydrostatic, rel=0.2)
