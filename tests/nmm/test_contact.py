"""Crack faces in contact: a block cut from a body by a crack right through it
rests on the crack's lower face; gravity tilted by theta makes that face an incline of
angle theta. Released at rest from the uncut body's static equilibrium (so that no impact
rocks it), with friction angle phi = 30 deg: at theta = 20 deg (tan theta < tan phi) it
sticks; at 35 and 45 deg it slides with a = g (sin theta - cos theta tan phi) within 2 %
(the rigid block's answer: the concrete-like E = 10 GPa makes its elastic modes faster
than the step, which the dissipative scheme damps); the closed faces penetrate less than
1e-3 of the element size throughout."""

import jax
import numpy as np
import pytest

import jaxfsi
from jaxfsi.nmm import contact, cover, dynamics, elastic, fracturing
from jaxfsi.nmm import scene as nmm_scene
from jaxfsi.nmm import step as nmm_step
from jaxfsi.nmm.model import SolidModel

H = 0.1  # element size [m]
WIDTH, HEIGHT, FACE = 1.0, 0.6, 0.35  # the block: y in [FACE, HEIGHT] (mid-cell: the crack cuts elements)
G, PHI, DT, N_STEPS = 9.81, np.radians(30.0), 1e-3, 300
MODEL = SolidModel(order=0, plane="strain")


@pytest.fixture(scope="module")
def body():
    mesh = cover.structured_mesh((0.0, 0.0), (WIDTH, HEIGHT), H)
    return cover.build_cover(mesh, np.array([[0, 0], [WIDTH, 0], [WIDTH, HEIGHT], [0, HEIGHT]], float))


def _material(theta):
    return elastic.Material(E=1.0e10, nu=0.25, rho=2000.0, gravity=(G * np.sin(theta), -G * np.cos(theta)),
                            t0=1e15, cohesion=1e15, phi=PHI)  # strong: the crack does not grow


def _scene(body, theta, u0=None, **extra):
    fixed = np.zeros((body.n_patches, 2), bool)
    fixed[nmm_scene.patches_on(body, (0, 0), (WIDTH, 0))] = True
    if u0 is None:
        return jaxfsi.make_solid_scene("uncut", cover=body, model=MODEL, material=_material(theta),
                                        fixed=fixed)
    return jaxfsi.make_solid_scene(
        "incline", cover=body, model=MODEL, material=_material(theta), fixed=fixed, u0=u0,
        probes=[("block", (0.5 * WIDTH, 0.5 * (FACE + HEIGHT)))], scheme=dynamics.dissipative(0.6), dt=DT,
        t_end=N_STEPS * DT, cracks=[np.array([[-0.05, FACE], [WIDTH + 0.05, FACE]])],
        growth_rule=fracturing.GrowthRule(1.5 * H, 4 * H, 1e-9), spare_elements=40, spare_patches=60,
        contact=contact.ContactRule(), **extra)


_static = jax.jit(nmm_step.static)
_run = jax.jit(jaxfsi.rollout, static_argnames=("n_steps",))


def _slide(body, theta_deg):
    """The block's slide along the face (t (n,), x (n,) [m]) and the deepest penetration [m]."""
    theta = np.radians(theta_deg)
    uncut = _scene(body, theta)
    state, _ = _static(uncut.solid, uncut.params)
    scene = _scene(body, theta, u0=np.asarray(state.motion.u))
    _, rec = _run(scene, scene.params, n_steps=N_STEPS)
    assert np.all(np.isfinite(np.asarray(rec.solid.probes)))
    solid = rec.solid
    return np.asarray(rec.t), np.asarray(solid.probes[:, 0, 0]), float(np.max(solid.crack.penetration))


def _acceleration(t, x):
    """a of the least-squares x = a t^2 / 2 + v t + c after the release's first 50 steps."""
    late = t > 50 * DT
    design = np.stack([0.5 * t[late] ** 2, t[late], np.ones(late.sum())], axis=1)
    return np.linalg.lstsq(design, x[late], rcond=None)[0][0]


@pytest.mark.parametrize("theta_deg", [35.0, 45.0])
def test_block_slides_with_coulomb_acceleration(body, theta_deg):
    t, x, penetration = _slide(body, theta_deg)
    theta = np.radians(theta_deg)
    expected = G * (np.sin(theta) - np.cos(theta) * np.tan(PHI))
    assert _acceleration(t, x) == pytest.approx(expected, rel=0.02)
    assert penetration < 1e-3 * H


def test_block_sticks_below_the_friction_angle(body):
    t, x, penetration = _slide(body, 20.0)
    free = 0.5 * G * np.sin(np.radians(20.0)) * t[-1] ** 2  # what it would slide frictionless: 0.15 m
    # the release's first step is frictionless (the friction's limit lags a step: no pressure
    # yet), a kick that friction stops within a few steps; then it holds
    assert abs(x[-1] - x[0]) < 1e-3 * free
    held = t >= 150 * DT
    assert np.ptp(x[held]) < 1e-7 * free
    assert 0 < penetration < 1e-3 * H


def test_contact_input_is_checked(body):
    with pytest.raises(ValueError, match="penalty"):
        contact.ContactRule(penalty=-1.0)
    with pytest.raises(ValueError, match="points"):
        contact.ContactRule(points=5)
    fixed = np.zeros((body.n_patches, 2), bool)
    fixed[nmm_scene.patches_on(body, (0, 0), (WIDTH, 0))] = True
    with pytest.raises(ValueError, match="crack faces"):
        jaxfsi.make_solid_scene("x", cover=body, model=MODEL, material=_material(0.0), fixed=fixed,
                                 scheme=dynamics.dissipative(0.6), dt=DT, t_end=DT,
                                 contact=contact.ContactRule())
