"""A horizontal harmonic ground acceleration of the supports (the Koyna dam's load): the
solid runs in the supports' frame under the body force -rho a_g(t). Far below the body's
first frequency the response follows the static one under the same body force: a clamped
column shaken at 1/100 of its first frequency, at the first peak of a_g, deflects as the
static solve under -rho A within the single-mode bound |u / u_s - 1| <= r / (1 - r^2) +
r^2 / (1 - r^2) (r the frequency ratio: the free vibration a sine started from rest sets
off, and the steady amplification)."""

import math

import jax
import numpy as np

import jaxfsi
from jaxfsi.nmm import cover, dynamics, elastic
from jaxfsi.nmm import scene as nmm_scene
from jaxfsi.nmm import step as nmm_step
from jaxfsi.nmm.model import SolidModel


def test_slow_ground_motion_deflects_the_column_as_its_static_body_force_does():
    width, height, E, rho, amplitude = 1.0, 4.0, 1e7, 1000.0, 2.0
    mesh = cover.structured_mesh((0.0, 0.0), (width, height), 0.25)
    body = cover.build_cover(mesh, np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]]))
    model = SolidModel(order=1, plane="stress")
    fixed = np.zeros((body.n_patches, model.dofs_per_patch), bool)
    fixed[nmm_scene.patches_on(body, (-0.1, 0.0), (width + 0.1, 0.0))] = True
    # the first bending frequency of the cantilever column, Euler-Bernoulli: about 1 Hz
    f1 = 1.875 ** 2 / (2 * math.pi) * math.sqrt(E * width ** 3 / 12 / (rho * width * height ** 4))
    ratio = 0.01
    frequency = ratio * f1
    quarter = 0.25 / frequency
    common = dict(cover=body, model=model, fixed=fixed, probes=[("top", (0.5 * width, height))])
    shaken = jaxfsi.make_solid_scene(
        "column", material=elastic.Material(E=E, nu=0.0, rho=rho), scheme=dynamics.AVERAGE_ACCELERATION,
        dt=quarter / 100, t_end=quarter, ground=(amplitude, frequency), **common)
    _, record = jax.jit(lambda p: jaxfsi.rollout(shaken, p, 100))(shaken.params)
    pushed = elastic.Material(E=E, nu=0.0, rho=rho, gravity=(-amplitude, 0.0))
    static = jaxfsi.make_solid_scene("column", material=pushed, **common)
    _, reference = jax.jit(nmm_step.static)(static.solid, static.params)
    u, u_static = float(record.solid.probes[-1, 0, 0]), float(reference.probes[0, 0])
    assert u_static < 0  # pushed against the ground's acceleration
    bound = (ratio + ratio ** 2) / (1 - ratio ** 2)
    assert abs(u / u_static - 1.0) <= bound  # measured 0.0062 against 0.0101
