"""The elastic rubber gate of Antoci, Gallati & Sibilla (2007): a water column released
through a gate clamped at its top, the gate's free end against the measured motion."""

import math

import numpy as np

from .. import reference
from ..nmm import cover as nmm_cover
from ..nmm import dynamics, elastic
from ..nmm import scene as nmm_scene
from ..nmm.model import SolidModel
from ..options import InterfaceOptions, SearchOptions, SPHOptions
from ..params import Params
from ..scene import make_scene, make_solid_scene, rectangle

#: The rubber: E = 7.8 MPa, nu = 0.47 as in SPHinXsys's 2D elastic-gate test (Han, Zhang &
#: Hu; tests/2d_examples/test_2d_elastic_gate), also a St. Venant-Kirchhoff plane model at
#: this dx, inside the ranges of the reference file's header (E 7.8-12 MPa, nu 0.4-0.49);
#: rho as measured. The tops of the ranges: ``E=12e6, nu=0.4``.
RUBBER = {"E": 7.8e6, "nu": 0.47, "rho": 1100.0}
#: the span of Antoci's record the r.m.s. error is taken over [s]
RMS_WINDOW_S = 0.36


def elastic_gate(dx=0.0025, *, width=0.1, water=0.14, gate=0.079, thickness=0.005, floor=0.6,
                 E=RUBBER["E"], nu=RUBBER["nu"], rho_s=RUBBER["rho"], rho0=1000.0, g=9.81, c0=None,
                 alpha=0.05, t_end=0.4, dt=None, force_dt=False, shepard_every=30, delta_sph=True,
                 kernel="gaussian", wall_model="dummy", load_model="reaction", mesh_size=None, order=1,
                 newton_iterations=2, newmark_gamma=0.9, max_neighbors=None, cell_capacity=None, skin=None,
                 load_relaxation=1.0, damping=None):
    """Water ``width`` x ``water`` [m] behind a rubber gate ``thickness`` x ``gate`` [m]
    (E [Pa], nu, rho_s [kg/m^3]: :data:`RUBBER`), the gate's top clamped to a rigid wall
    that holds the water above it, its lower end free just above the floor, which runs
    ``floor`` [m] downstream; spacing ``dx`` [m]; c0 [m/s] defaults to 10 sqrt(2 g water),
    ten times the fastest water (at 10 sqrt(g water) the density varies by ~2 % and the
    peak opening reads 6 % lower at dx 2.5 mm).

    The gate is an NMM solid (plane strain, total-Lagrangian St. Venant-Kirchhoff for its
    ~30 degree swing, linear covers on a mesh of ``mesh_size`` [m], default thickness / 2,
    ``newton_iterations`` a step, :func:`~jaxfsi.nmm.dynamics.dissipative` Newmark) loaded
    through boundary particles on both faces and its free end (``wall_model``,
    ``load_model`` as for the tank; ``load_relaxation`` as in :func:`jaxfsi.make_scene`:
    at c0 = 20 sqrt(g water), 0.5 runs at dx 5 mm but not at 2.5 mm, see docs/validation.md);
    ``damping`` [1/s]: the rubber's mass-proportional damping rate (None: none).
    Metrics: the free end's peak horizontal and vertical
    displacement and their times, and the r.m.s. error of both curves over [0, 0.36] s
    against Antoci et al.'s measurement.
    """
    for name, value in (("width", width), ("water", water), ("gate", gate), ("thickness", thickness),
                        ("floor", floor)):
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value}")
    if gate >= water:
        raise ValueError(f"the gate ({gate} m) must be shorter than the water is deep ({water} m)")
    v_max = math.sqrt(2 * g * water)  # the fastest water: a free fall through the column's height
    c0 = 10.0 * v_max if c0 is None else c0  # Monaghan's rule, density within ~1 %
    params = Params(rho0=rho0, c0=c0, alpha=alpha, gravity=(0.0, -g))
    top = water + 0.02
    x1 = width + thickness
    material = elastic.Material(E=E, nu=nu, rho=rho_s, damping=damping or 0.0, gravity=(0.0, -g))
    solid = _gate(width, gate, thickness, mesh_size or thickness / 2, order, newton_iterations,
                  dynamics.dissipative(newmark_gamma), material, damping is not None)
    walls = [np.array([[0.0, top], [0.0, 0.0], [x1 + floor, 0.0]]),  # back wall and floor
             np.array([[width, gate], [width, top]])]  # the rigid wall above the clamp
    margin = 4 * dx
    return make_scene(
        "elastic-gate", dx=dx, fluid=[rectangle(0.0, 0.0, width, water)], walls=walls,
        lower=(-margin, -margin), upper=(x1 + floor + margin, top + margin), params=params,
        initial_pressure=lambda x: rho0 * g * (water - x[:, 1]), v_ref=v_max,
        t_end=t_end, dt=dt, force_dt=force_dt,
        sph=SPHOptions(kernel, wall_model=wall_model, shepard_every=shepard_every, delta_sph=delta_sph),
        search=SearchOptions(skin, cell_capacity, max_neighbors),
        metrics=_metrics, info={"width": width, "water": water}, solid=solid,
        # each face its own layers; the free end's first, so that it keeps the corners
        wetted=[np.array(face) for face in (((x1, 0.0), (width, 0.0)), ((x1, gate), (x1, 0.0)),
                                            ((width, 0.0), (width, gate)))],
        interface=InterfaceOptions(load_model, load_relaxation),
    )


def _gate(width, gate, thickness, mesh_size, order, newton_iterations, scheme, material, damped):
    """The gate [width, width + thickness] x [0, gate], clamped along its top edge; probe at
    the middle of its free end."""
    cells = max(int(round(thickness / mesh_size)), 1)
    size = thickness / cells
    # mesh lines through the clamped top edge; the free end need not lie on one
    mesh = nmm_cover.structured_mesh((width, 0.0), (width + thickness, gate), size, origin=(width, gate))
    cover = nmm_cover.build_cover(mesh, rectangle(width, 0.0, width + thickness, gate))
    model = SolidModel(order=order, plane="strain", kinematics="svk", damping=damped)
    fixed = np.zeros((cover.n_patches, model.dofs_per_patch), bool)
    fixed[nmm_scene.patches_on(cover, (width - size, gate), (width + thickness + size, gate))] = True
    if not fixed.any():
        raise ValueError("no patch lies on the gate's clamped edge")
    return make_solid_scene(
        "gate", cover=cover, model=model, material=material, fixed=fixed,
        probes=[("tip", (width + 0.5 * thickness, 0.0))], scheme=scheme,
        options=dynamics.SolverOptions(newton_iterations=newton_iterations))


def _metrics(scene, records, final, frames):
    ref = reference.antoci_gate()
    t = np.asarray(records["t"])
    tip = np.asarray(records["solid_probes"])[:, 0]
    metrics = {}
    for k, axis in enumerate(("ux", "uy")):
        u = tip[:, k]
        peak = int(np.argmax(u))
        r = ref[f"{axis}_m"]
        t_ref = float(ref["t_s"][np.argmax(r)])
        error = (abs(float(u[peak]) - float(np.max(r))) / float(np.max(r)) if t[-1] >= t_ref * (1 - 1e-9)
                 else reference.Unavailable(f"the run ended at {t[-1]:.4g} s, before the measured peak "
                                            f"at {t_ref:.4g} s"))
        metrics.update({
            f"gate_tip_{axis}_max_m": float(u[peak]), f"gate_tip_{axis}_max_t_s": float(t[peak]),
            f"gate_tip_{axis}_max_ref_m": float(np.max(r)), f"gate_tip_{axis}_max_t_ref_s": t_ref,
            f"gate_tip_{axis}_max_rel_error": error,
        })
        if t[-1] >= RMS_WINDOW_S * (1 - 1e-9):
            inside = ref["t_s"] <= RMS_WINDOW_S
            model = np.interp(ref["t_s"][inside], np.concatenate([[0.0], t]), np.concatenate([[0.0], u]))
            rms = float(np.sqrt(np.mean((model - r[inside]) ** 2)))
        else:
            rms = reference.Unavailable(f"the run ended at {t[-1]:.4g} s, before its window "
                                        f"[0, {RMS_WINDOW_S}] s ended")
        metrics[f"gate_tip_{axis}_rms_error_m"] = rms
    every = max(len(t) // 2000, 1)
    series = {"gate_tip": {"t": t[::every].tolist(), "ux": tip[::every, 0].tolist(),
                           "uy": tip[::every, 1].tolist()}}
    return metrics, series
