"""The oscillating plate of Gray, Monaghan & Swift (2001): a clamped plate set moving in
its first mode; its plane-strain period against linear theory."""

import math

import numpy as np

from .. import reference
from ..nmm import dynamics, elastic
from ..nmm.model import SolidModel
from ..scene import make_solid_scene
from . import shared

KL = 1.8751040687  # first root of cos(kL) cosh(kL) = -1


def mode_shape(x, length):
    """First clamped-free mode phi(x) (phi(0) = phi'(0) = 0) and its slope dphi/dx."""
    k = KL / length
    s = (math.cosh(KL) + math.cos(KL)) / (math.sinh(KL) + math.sin(KL))
    phi = np.cosh(k * x) - np.cos(k * x) - s * (np.sinh(k * x) - np.sin(k * x))
    dphi = k * (np.sinh(k * x) + np.sin(k * x) - s * (np.cosh(k * x) - np.cos(k * x)))
    return phi, dphi


def plate_period(length, height, E, nu, rho):
    """T = 2 pi / omega, omega^2 = E H^2 k^4 / (12 rho (1 - nu^2)), k L = 1.875 (plane strain)."""
    k = KL / length
    return 2 * math.pi / math.sqrt(E * height ** 2 * k ** 4 / (12 * rho * (1 - nu ** 2)))


def oscillating_plate(length=0.2, height=0.02, E=2.0e6, nu=0.3975, rho=1000.0, vf=0.01,
                      mesh_size=None, *, order=1, periods=10, steps_per_period=50, rtol=None):
    """Plate ``length`` x ``height`` [m] clamped at x = 0 (plane strain), started with the
    velocity v_y(x) = vf c0 phi(x) / phi(L) of its first mode, c0 = sqrt(K / rho) the bulk
    sound speed (Gray et al. 2001), and run ``periods`` periods with average-acceleration
    Newmark. ``mesh_size`` defaults to height/4. Metrics: ``period_s`` against linear
    theory (``period_ref_s``, about 0.254 s) and ``energy_drift_rel``.
    """
    mesh_size = height / 4 if mesh_size is None else mesh_size
    model = SolidModel(order=order, plane="strain")
    material = elastic.Material(E=E, nu=nu, rho=rho)
    cover, fixed = shared.clamped_beam(length, height, mesh_size, True, model)
    c0 = math.sqrt(E / (3 * (1 - 2 * nu)) / rho)
    x_node = cover.mesh.nodes[cover.patch_node]
    phi, dphi = mode_shape(x_node[:, 0], length)
    scale = vf * c0 / mode_shape(np.array(length), length)[0]
    v0 = np.zeros((cover.n_patches, model.dofs_per_patch))
    v0[:, 1] = scale * phi
    if order == 1:
        v0[:, 4] = scale * dphi  # A_i[1, 0] = dv_y/dx at the patch's node
    v0[fixed] = 0.0
    T = plate_period(length, height, E, nu, rho)
    return make_solid_scene(
        "oscillating-plate", cover=cover, model=model, material=material, fixed=fixed,
        probes=(("tip", (length, 0.5 * height)),), scheme=dynamics.AVERAGE_ACCELERATION,
        options=dynamics.SolverOptions(rtol=rtol), dt=T / steps_per_period, t_end=periods * T,
        v0=v0, metrics=_metrics(T), info={"length": length, "height": height},
        save_every=max(steps_per_period // 2, 1))


def _metrics(period_ref):
    def metrics(scene, records, final, frames):
        T = shared.period(records["t"], records["tip"][:, 1])
        return ({"period_s": T, "period_ref_s": period_ref,
                 "period_rel_error": reference.rel_error(T, period_ref),
                 "energy_drift_rel": shared.energy_drift(records["energy"]),
                 "tip_amplitude_m": float(np.max(np.abs(records["tip"][:, 1])))},
                {"tip": shared.tip_series(records)})

    return metrics
