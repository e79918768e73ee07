"""The paper's hydrostatic pressure test (section 5.1, Figs. 10-12): water at rest in a
tank whose walls are an NMM solid (default) or rigid walls."""

import math

import numpy as np

from .. import reference
from ..nmm import elastic
from ..options import InterfaceOptions, SearchOptions, SPHOptions
from ..params import Params
from ..scene import make_scene, rectangle
from ..sph.observers import KineticEnergy, PressureProbe
from .shared import CONCRETE, tank_walls


def hydrostatic_tank(width=0.5, height=0.5, depth=0.48, wall=0.1, dx=0.02, walls="nmm", *,
                     wall_model=None, rho0=1000.0, g=9.8, c0=None, alpha=0.05,
                     t_end=1.1, dt=None, force_dt=False, shepard_every=30, delta_sph=True,
                     kernel="gaussian", max_neighbors=None, cell_capacity=None, skin=None,
                     E=CONCRETE["E"], nu=CONCRETE["nu"], rho_s=CONCRETE["rho"], mesh_size=0.05,
                     order=0, load_model="reaction", newmark_gamma=0.6):
    """Water of ``depth`` at rest in a tank ``width`` x ``height`` [m] (inside), walls ``wall``
    thick [m]; spacing ``dx`` [m].

    ``walls="nmm"`` (default): the tank is an NMM solid (plane strain, ``order`` 0: the
    paper's constant covers, mesh ``mesh_size`` [m], material E [Pa], nu, rho_s [kg/m^3],
    concrete by default) resting on its outer bottom face, loaded through its boundary
    particles: ``wall_model`` "dummy" (default: Adami et al.'s layers inside the walls,
    moving with them) with ``load_model`` "reaction", or "virtual" (the paper's single
    layer on the inner faces, eq. 9) with "pressure" (eq. 10) or "reaction"; dt defaults
    to the paper's 1e-4 s; the walls step by dissipative Newmark (``newmark_gamma``, as
    every staggered coupled scene, :func:`~jaxfsi.nmm.dynamics.dissipative`).
    ``walls="rigid"``: fixed walls, ``wall_model`` "dummy" (default) or "virtual".
    ``kernel``: "gaussian" (the paper's, eq. 2), "wendland" or "cubic". c0 defaults to
    10 sqrt(g depth). Metrics: bottom pressure against rho g d (eq. 9 at 7 points of the
    bottom; NMM walls also the traction the fluid puts on the bottom, load per spacing /
    spacing, as ``bottom_load_pressure_pa``), r.m.s. speed; with NMM walls the load per
    particle spacing on the bottom against rho g d dx.
    """
    if walls not in ("nmm", "rigid"):
        raise ValueError(f"walls must be 'nmm' or 'rigid', got {walls!r}")
    for name, value in (("width", width), ("height", height), ("depth", depth), ("wall", wall)):
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value}")
    if depth > height:
        raise ValueError(f"depth={depth} exceeds the tank height={height}")
    c0 = 10.0 * math.sqrt(g * depth) if c0 is None else c0
    params = Params(rho0=rho0, c0=c0, alpha=alpha, gravity=(0.0, -g))
    probes = tuple((float(x), 0.0) for x in np.linspace(0.2 * width, 0.8 * width, 7))
    inner = np.array([[0.0, height], [0.0, 0.0], [width, 0.0], [width, height]])
    common = dict(
        dx=dx, fluid=[rectangle(0.0, 0.0, width, depth)],
        lower=(-wall, -wall), upper=(width + wall, height + wall),
        params=params, initial_pressure=lambda x: rho0 * g * (depth - x[:, 1]),
        v_ref=math.sqrt(g * depth), t_end=t_end, force_dt=force_dt,
        sph=SPHOptions(kernel, wall_model=wall_model or "dummy", shepard_every=shepard_every,
                        delta_sph=delta_sph),
        search=SearchOptions(skin, cell_capacity, max_neighbors),
        observers=(("bottom", PressureProbe(probes)), ("energy", KineticEnergy(dx * dx))),
        metrics=_metrics,
        info={"width": width, "depth": depth, "g": g, "rho0": rho0, "dx": dx, "walls": walls},
    )
    if walls == "rigid":
        return make_scene("hydrostatic-tank", walls=[inner], dt=dt, **common)
    dt = 1e-4 if dt is None else dt
    material = elastic.Material(E=E, nu=nu, rho=rho_s, gravity=(0.0, -g))
    solid = tank_walls(width, height, wall, mesh_size, order, material, dt, t_end, newmark_gamma,
                       probes=[("bottom_centre", (0.5 * width, 0.0)), ("wall_top", (0.0, height))])
    return make_scene("hydrostatic-tank", dt=dt, solid=solid, wetted=[inner],
                      interface=InterfaceOptions(load_model), **common)


def _metrics(scene, records, final, frames):
    rho0, g, depth = scene.get("rho0"), scene.get("g"), scene.get("depth")
    ref = rho0 * g * depth
    t = records["t"]
    # Mean over the last period 4 d / c0 of the column's acoustic mode, which the
    # artificial viscosity damps only slowly.
    last = t >= t[-1] - 4.0 * depth / float(scene.params.c0)
    p_bottom = float(np.mean(records["bottom"][last]))
    rms = float(np.asarray(records["energy"])[-1, 1])
    metrics = {
        "bottom_pressure_pa": p_bottom,
        "bottom_pressure_ref_pa": ref,
        "bottom_pressure_rel_error": abs(p_bottom - ref) / ref,
        "rms_speed_m_s": rms,
        "rms_speed_ref_m_s": 0.01 * math.sqrt(g * depth),
        "wall_crossings": reference.wall_crossings(frames, (0.0, 0.0), (scene.get("width"), np.inf)),
    }
    every = max(len(t) // 2000, 1)
    series = {
        "bottom_pressure": {"t_s": t[::every].tolist(),
                            "p_pa": np.mean(records["bottom"], axis=1)[::every].tolist()},
        "rms_speed": {"t_s": t[::every].tolist(),
                      "v_m_s": np.asarray(records["energy"])[::every, 1].tolist()},
    }
    if scene.get("walls") == "nmm":
        more, extra = _bottom_loads(scene, records, last, ref * scene.get("dx"))
        load = more["bottom_point_load_n"]
        metrics.update(more)
        if isinstance(load, reference.Unavailable):
            metrics.update(bottom_load_pressure_pa=load, bottom_load_pressure_rel_error=load)
        else:
            traction = load / scene.get("dx")
            metrics.update(bottom_load_pressure_pa=traction,
                           bottom_load_pressure_rel_error=abs(traction - ref) / ref)
        series.update(extra)
    return metrics, series


def _bottom_loads(scene, records, window, ref):
    """The load the fluid puts on the tank bottom per particle spacing [N/m], averaged over
    ``window``, against rho g d dx, away from the corners (three smoothing lengths): each
    bottom virtual particle's (eq. 10 or its reaction), or for dummy particles the sum over
    each lattice column whose feet are on the bottom."""
    x0 = np.asarray(scene.interface.x0)
    load = np.mean(-np.asarray(records["virtual_load"])[window][:, :, 1], axis=0)  # downward
    width, dx = scene.get("width"), scene.get("dx")
    under = (np.abs(x0[:, 1]) < 1e-9) & (x0[:, 0] > 0) & (x0[:, 0] < width)  # feet on the bottom
    column = np.round(x0[under, 0] / dx - 0.5).astype(int)
    columns, which = np.unique(column, return_inverse=True)
    per_column = np.bincount(which, load[under])
    x = (columns + 0.5) * dx
    margin = 3.0 * scene.fluid.structure.h
    inner = (x > margin) & (x < width - margin)
    metrics = {"bottom_point_load_ref_n": ref, "bottom_point_load_particles": int(inner.sum())}
    if inner.any():
        mean = float(np.mean(per_column[inner]))
        metrics.update(bottom_point_load_n=mean, bottom_point_load_rel_error=abs(mean - ref) / ref,
                       bottom_point_load_max_rel_error=float(np.max(np.abs(per_column[inner] - ref)) / ref))
    else:
        why = reference.Unavailable(f"no bottom particle lies three smoothing lengths ({margin:.3g} m) from "
                                    f"both corners of the {width:.3g} m tank")
        metrics.update(dict.fromkeys(("bottom_point_load_n", "bottom_point_load_rel_error",
                                      "bottom_point_load_max_rel_error"), why))
    series = {"bottom_point_load": {"x_m": x.tolist(), "load_n": per_column.tolist()}}
    return metrics, series
