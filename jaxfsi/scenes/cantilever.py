"""A cantilever under a tip shear load: statics against Timoshenko beam theory, dynamics
(released from its static deflection) against the Euler-Bernoulli first-mode period."""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import reference
from ..nmm import dynamics, elastic
from ..nmm import scene as nmm_scene
from ..nmm import step as nmm_step
from ..nmm.model import SolidModel
from ..scene import make_solid_scene
from . import shared


def timoshenko_tip_deflection(length, height, E, nu, load, plane="stress"):
    """Tip deflection [m] of a clamped beam (unit thickness) under an end shear ``load``
    [N/m]: P L^3 / (3 E I) + P L / (kappa G A), kappa = 5/6 (plane strain: E / (1 - nu^2),
    nu / (1 - nu))."""
    if plane == "strain":
        E, nu = E / (1 - nu ** 2), nu / (1 - nu)
    inertia = height ** 3 / 12
    G = E / (2 * (1 + nu))
    return load * length ** 3 / (3 * E * inertia) + load * length / (5 / 6 * G * height)


def euler_bernoulli_period(length, height, E, rho, nu=0.0, plane="stress"):
    """First-mode period [s] of a clamped-free beam: omega = (1.8751)^2 sqrt(E I / (rho A L^4))."""
    if plane == "strain":
        E = E / (1 - nu ** 2)
    kl = 1.8751040687
    omega = kl ** 2 * math.sqrt(E * height ** 2 / (12 * rho * length ** 4))
    return 2 * math.pi / omega


def cantilever(length=1.0, height=0.1, E=2.0e11, nu=0.3, rho=7850.0, load=1.0e3, mesh_size=None,
               conforming=True, dynamic=False, *, order=1, plane="stress", periods=10,
               steps_per_period=100, rtol=None, from_rest=False, damping=None):
    """Steel-like cantilever ``length`` x ``height`` [m] clamped at x = 0, a parabolic shear
    traction of resultant ``load`` [N/m] (downward) at the free end.

    ``mesh_size`` [m] defaults to height/4; ``conforming=False`` uses a cover whose lines
    miss the top, bottom and free end. ``order``: cover functions, 0 (constant, the
    paper's) or 1 (linear). Static: one solve, metrics ``tip_deflection_m`` against
    Timoshenko. ``dynamic=True``: released from the static deflection and run ``periods``
    Euler-Bernoulli periods with average-acceleration Newmark; metrics ``period_s``,
    ``energy_drift_rel``. ``from_rest=True`` (dynamic): instead, the beam starts at rest
    and undeformed under the load applied at t = 0, so that it swings about the static
    deflection (the tip history then depends on E and rho separately, not on E / rho
    alone: what a calibration of both needs). ``damping`` [1/s]: a mass-proportional
    damping rate (None: undamped, no damping term in the step).
    """
    mesh_size = height / 4 if mesh_size is None else mesh_size
    if not 0 < mesh_size <= height:
        raise ValueError(f"mesh_size must be positive and at most the beam's height {height} m (one element "
                         f"across it at the least), got {mesh_size}")
    model = SolidModel(order=order, plane=plane, damping=damping is not None)
    material = elastic.Material(E=E, nu=nu, rho=rho, damping=damping or 0.0)
    cover, fixed = shared.clamped_beam(length, height, mesh_size, conforming, model)

    def traction(s):
        y = s * height
        return np.stack([0 * y, -6 * load / height ** 3 * y * (height - y)], axis=1)

    tip_load = nmm_scene.edge_load(cover, (length, 0.0), (length, height), traction)
    probes = (("tip", (length, 0.5 * height)),)
    options = dynamics.SolverOptions(rtol=rtol)
    ref = timoshenko_tip_deflection(length, height, E, nu, load, plane)
    info = {"length": length, "height": height, "load": load}
    static = make_solid_scene("cantilever", cover=cover, model=model, material=material,
                                      fixed=fixed, loads=[tip_load], probes=probes, options=options,
                                      metrics=_static_metrics(ref), info=info)
    if not dynamic:
        return static
    period_ref = euler_bernoulli_period(length, height, E, rho, nu, plane)
    dt = period_ref / steps_per_period
    dynamic_scene = functools.partial(
        make_solid_scene, "cantilever", cover=cover, model=model, material=material, fixed=fixed,
        probes=probes, scheme=dynamics.AVERAGE_ACCELERATION, options=options, dt=dt,
        t_end=periods * period_ref, metrics=_dynamic_metrics(period_ref), info=info,
        save_every=max(steps_per_period // 4, 1))
    if from_rest:
        return dynamic_scene(loads=[tip_load])
    state, record = jax.jit(nmm_step.static)(static.solid, material)
    if not bool(record.info.converged):
        raise RuntimeError(f"the static solve for the initial deflection missed its tolerance (relative "
                           f"residual {float(record.info.cg_residual):.3g}); loosen rtol or refine")
    return dynamic_scene(u0=jnp.asarray(state.motion.u))


def _static_metrics(ref):
    def metrics(scene, records, final, frames):
        tip = -float(records["tip"][-1, 1])
        return ({"tip_deflection_m": tip, "tip_deflection_ref_m": ref,
                 "tip_deflection_rel_error": abs(tip - ref) / ref},
                {"tip": shared.tip_series(records)})

    return metrics


def _dynamic_metrics(period_ref):
    def metrics(scene, records, final, frames):
        T = shared.period(records["t"], records["tip"][:, 1])
        return ({"period_s": T, "period_ref_s": period_ref,
                 "period_rel_error": reference.rel_error(T, period_ref),
                 "energy_drift_rel": shared.energy_drift(records["energy"])},
                {"tip": shared.tip_series(records)})

    return metrics
