"""Turek & Hron (2006) CSM3: an elastic beam hanging off a rigid cylinder, falling under
gravity from rest — large deflection (total-Lagrangian St. Venant-Kirchhoff) against the
benchmark's finite-element reference."""

import math

import numpy as np

from .. import reference
from ..nmm import dynamics, elastic
from ..nmm.model import SolidModel
from ..scene import make_solid_scene
from . import shared

CENTRE, RADIUS = (0.2, 0.2), 0.05


def csm3_beam(mesh_size=None, *, order=1, E=1.4e6, nu=0.4, rho=1000.0, g=2.0, dt=0.005, t_end=10.0,
              newton_iterations=4, rtol=None):
    """The CSM3 beam, 0.02 m high, from the cylinder (centre (0.2, 0.2), radius 0.05 m) to
    x = 0.6 m, plane strain, clamped where it meets the cylinder: the straight edge
    x = 0.2 + sqrt(0.05^2 - 0.01^2) = 0.24899 m (the arc bulges 1 mm beyond it at mid-height).
    ``mesh_size`` defaults to 0.01 m (two cells through the height); average-acceleration
    Newmark at the reference's dt = 0.005 s with ``newton_iterations`` per step.
    Metrics over t in [5, 10] s: mean and amplitude of the tip's u_x and u_y and the
    frequency, each against the reference computed the same way.
    """
    height = 0.02
    x0 = CENTRE[0] + math.sqrt(RADIUS ** 2 - (height / 2) ** 2)
    mesh_size = height / 2 if mesh_size is None else mesh_size
    model = SolidModel(order=order, plane="strain", kinematics="svk")
    material = elastic.Material(E=E, nu=nu, rho=rho, gravity=(0.0, -g))
    cover, fixed = shared.clamped_beam(0.6 - x0, height, mesh_size, True, model,
                                      corner=(x0, CENTRE[1] - height / 2))
    return make_solid_scene(
        "csm3-beam", cover=cover, model=model, material=material, fixed=fixed,
        probes=(("tip", (0.6, CENTRE[1])),), scheme=dynamics.AVERAGE_ACCELERATION,
        options=dynamics.SolverOptions(newton_iterations=newton_iterations, rtol=rtol), dt=dt,
        t_end=t_end, metrics=metrics(min(t_end, 10.0)),
        info={"length": 0.6 - x0, "height": height}, save_every=100)


def metrics(horizon):
    """The scene's ``metrics(scene, records, final, frames)``: the tip's motion against the
    reference over the second half of the run up to ``horizon`` [s] (the benchmark's [5, 10]
    s for a full run; a run stopped sooner, by ``n_steps``, its own second half)."""

    def summarise(scene, records, final, frames):
        t, tip = records["t"], records["tip"]
        end = min(horizon, float(t[-1]))
        window = (0.5 * end, end)
        ref = reference.turek_hron_csm3()
        out = {"window_s": list(window), "newton_residual_max_n": float(records["newton_residual"].max())}
        if np.sum((t >= window[0]) & (t <= window[1])) < 3:
            reason = reference.Unavailable(f"the run ended at {float(t[-1]):.4g} s: too few steps for an "
                                           "oscillation")
            out.update({f"tip_{axis}_{name}": reason for axis in ("ux", "uy") for name in
                        ("mean_m", "mean_rel_error", "amplitude_m", "amplitude_rel_error")})
            out.update({"frequency_hz": reason, "frequency_rel_error": reason})
            return out, {"tip": shared.tip_series(records)}
        for k, axis in enumerate(("ux", "uy")):
            mean, amp, freq = reference.oscillation(t, tip[:, k], window)
            r_mean, r_amp, r_freq = reference.oscillation(ref["t_s"], ref[f"{axis}_m"], window)
            for name, value, rv in (("mean", mean, r_mean), ("amplitude", amp, r_amp)):
                out[f"tip_{axis}_{name}_m"] = value
                out[f"tip_{axis}_{name}_ref_m"] = rv
                out[f"tip_{axis}_{name}_rel_error"] = abs(value - rv) / abs(rv)
            if axis == "uy":
                out.update({"frequency_hz": freq, "frequency_ref_hz": r_freq,
                            "frequency_rel_error": abs(freq - r_freq) / r_freq})
        return out, {"tip": shared.tip_series(records)}

    return summarise
