"""A water column on a clamped elastic plate: the plate's mean deflection
under the water's weight and its own against clamped-clamped plate theory."""

import math

import numpy as np

from ..driver import simulate
from ..nmm import cover as nmm_cover
from ..nmm import dynamics, elastic
from ..nmm import scene as nmm_scene
from ..nmm.model import SolidModel
from ..options import InterfaceOptions, SearchOptions, SPHOptions
from ..params import Params
from ..scene import make_scene, make_solid_scene, rectangle


def midspan_deflection(width, water, thickness, E, nu, rho_f, rho_s, g):
    """w = q L^4 / (384 D) [m] of a clamped-clamped plate strip (plane strain), q = g
    (rho_f H + rho_s t) [Pa], D = E t^3 / (12 (1 - nu^2)) (the issue's 0.0026 = 1/384)."""
    D = E * thickness**3 / (12.0 * (1.0 - nu**2))
    return g * (rho_f * water + rho_s * thickness) * width**4 / (384.0 * D)


def hydrostatic_plate(width=1.0, water=2.0, thickness=0.05, dx=0.05, *, E=67.5e9, nu=0.3, rho_s=2700.0,
                      rho0=1000.0, g=9.81, c0=None, alpha=0.05, t_end=0.5, dt=None, force_dt=False,
                      shepard_every=30, delta_sph=True, kernel="gaussian", wall_model="dummy",
                      load_model="reaction", mesh_size=None, order=1, newmark_gamma=0.6,
                      max_neighbors=None, cell_capacity=None, skin=None, rtol=None,
                      interface_impedance=False):
    """Water ``water`` [m] deep over a plate ``width`` x ``thickness`` [m] clamped at both
    ends (aluminium: E [Pa], nu, rho_s [kg/m^3]), rigid side walls; spacing ``dx`` [m].

    The plate is an NMM solid (plane strain, linear covers, mesh ``mesh_size`` [m],
    default thickness / 2) loaded through its boundary particles (``wall_model`` "dummy"
    with ``load_model`` "reaction", or "virtual" with "pressure" (eq. 10) or "reaction"),
    stepped by :func:`~jaxfsi.nmm.dynamics.dissipative` Newmark (``newmark_gamma``; 0.5
    is average acceleration, unstable here). The water starts at hydrostatic pressure and
    the plate flat, so the plate rings about its static deflection. Metrics: the mean
    mid-span deflection over t in [0.25, 0.5] s against :func:`midspan_deflection` and
    :func:`solid_alone_deflection`. ``rtol``: the CG tolerance (default
    :class:`~jaxfsi.nmm.dynamics.SolverOptions`'). ``interface_impedance``: the water's
    impedance taken implicitly (:func:`~jaxfsi.scene.make_scene`; a plate lighter than
    rho0 c0 dt per unit area needs it).
    """
    for name, value in (("width", width), ("water", water), ("thickness", thickness)):
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value}")
    c0 = 10.0 * math.sqrt(g * water) if c0 is None else c0
    params = Params(rho0=rho0, c0=c0, alpha=alpha, gravity=(0.0, -g))
    top = water + 0.1 * width
    scheme = dynamics.dissipative(newmark_gamma)
    solid = _plate(width, thickness, mesh_size or thickness / 2, order, scheme,
                   elastic.Material(E=E, nu=nu, rho=rho_s, gravity=(0.0, -g)),
                   dynamics.SolverOptions(rtol=rtol))
    ref = midspan_deflection(width, water, thickness, E, nu, rho0, rho_s, g)
    margin = 4 * dx
    return make_scene(
        "hydrostatic-plate", dx=dx, fluid=[rectangle(0.0, 0.0, width, water)],
        walls=[np.array([[0.0, top], [0.0, 0.0]]), np.array([[width, 0.0], [width, top]])],
        lower=(-margin, -thickness - margin), upper=(width + margin, top + margin),
        params=params, initial_pressure=lambda x: rho0 * g * (water - x[:, 1]),
        v_ref=math.sqrt(g * water), t_end=t_end, dt=dt, force_dt=force_dt,
        sph=SPHOptions(kernel, wall_model=wall_model, shepard_every=shepard_every, delta_sph=delta_sph),
        search=SearchOptions(skin, cell_capacity, max_neighbors), metrics=_metrics,
        info={"ref": ref, "width": width, "water": water, "thickness": thickness, "g": g},
        solid=solid, wetted=[np.array([[0.0, 0.0], [width, 0.0]])],
        interface=InterfaceOptions(load_model, impedance=interface_impedance),
    )


def _plate(width, thickness, mesh_size, order, scheme, material, options=None):
    """The plate [0, width] x [-thickness, 0] on a structured cover, clamped at both ends,
    under its own weight; probe at mid-span, mid-depth."""
    cells = max(int(round(width / mesh_size)), 1)
    mesh = nmm_cover.structured_mesh((0.0, -thickness), (width, 0.0), width / cells,
                                     origin=(0.0, -thickness))
    cover = nmm_cover.build_cover(mesh, rectangle(0.0, -thickness, width, 0.0))
    model = SolidModel(order=order, plane="strain")
    fixed = np.zeros((cover.n_patches, model.dofs_per_patch), bool)
    for x in (0.0, width):
        fixed[nmm_scene.patches_on(cover, (x, -thickness), (x, 0.0))] = True
    return make_solid_scene(
        "plate", cover=cover, model=model, material=material, fixed=fixed,
        probes=[("midspan", (0.5 * width, -0.5 * thickness))], scheme=scheme, options=options)


def solid_alone_deflection(scene):
    """Mid-span deflection [m] of the scene's NMM plate alone under the water's weight
    rho0 g H as a pressure on its top face (one static solve): the coupling's exact answer
    on this cover."""
    solid, width, water = scene.solid, scene.get("width"), scene.get("water")
    q = scene.params.rho0 * scene.get("g") * water
    points, forces = nmm_scene.edge_load(solid.cover, (0.0, 0.0), (width, 0.0),
                                       lambda s: np.tile([0.0, -q], (len(s), 1)))
    static = make_solid_scene(
        "plate-alone", cover=solid.cover, model=solid.structure.model, material=scene.params.solid,
        fixed=np.asarray(solid.free) == 0, loads=[(points, forces)],
        probes=[("midspan", (0.5 * width, -0.5 * scene.get("thickness")))])
    return -float(simulate(static).records["midspan"][-1, 1])


def _metrics(scene, records, final, frames):
    t = records["t"]
    window = (t >= 0.25) & (t <= 0.5)
    if not window.any():
        window = t >= 0.5 * t[-1]  # a short run: its second half
    w = -np.asarray(records["solid_probes"])[:, 0, 1]
    mean, ref = float(np.mean(w[window])), scene.get("ref")
    metrics = {
        "midspan_deflection_m": mean,
        "midspan_deflection_ref_m": ref,
        "midspan_deflection_rel_error": abs(mean - ref) / ref,
        "midspan_deflection_solid_alone_m": solid_alone_deflection(scene),
        "midspan_ringing_m": float(0.5 * (w[window].max() - w[window].min())),
        "window_s": [float(t[window][0]), float(t[window][-1])],
    }
    every = max(len(t) // 2000, 1)
    return metrics, {"midspan": {"t_s": t[::every].tolist(), "w_m": w[::every].tolist()}}
