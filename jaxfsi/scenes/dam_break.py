"""The paper's dam break (section 5.2, Fig. 13; Colagrossi & Landrini 2003), rigid walls.

Validated against Buchner's (2002) pressure at sensor P1 on the right wall, read at
0.2 H above the floor as the peers that compare with this record read it (the reference
file's header); the pressure 0.16 m up, the height an earlier header gave, is recorded
beside it.
"""

import inspect
import math

import numpy as np

from .. import reference
from ..nmm import elastic
from ..options import InterfaceOptions, SearchOptions, SPHOptions
from ..params import Params
from ..scene import make_scene, rectangle
from ..sph.observers import PressureProbe, RunUp, SurgeFront
from .shared import CONCRETE, tank_walls

P1_HEIGHT_OVER_H = 0.2
HIGH_SENSOR = 0.16


def column_pressure(x, H, L, rho0, g, terms=60):
    """Initial pressure [Pa] of a column H high, L wide, at points x (n, 2) [m].

    The solution of Laplace's equation with p = 0 on the free top (y = H) and front
    (x = L) and dp/dn = rho g n_y on the floor and back wall (Colagrossi & Landrini 2003):
    ``p = rho g [(H - y) - sum_n 2/(H k_n^2) cos(k_n y) cosh(k_n x)/cosh(k_n L)]``,
    k_n = (2n + 1) pi / (2H).
    """
    xx, yy = x[:, 0:1], x[:, 1:2]
    k = (2 * np.arange(terms) + 1) * np.pi / (2 * H)
    cosh_ratio = np.exp(k * (xx - L)) * (1 + np.exp(-2 * k * xx)) / (1 + np.exp(-2 * k * L))
    series = np.sum(2.0 / (H * k**2) * np.cos(k * yy) * cosh_ratio, axis=1)
    return rho0 * g * np.clip((H - yy[:, 0]) - series, 0.0, None)


def dam_break(H=0.6, L=1.2, tank_length=3.22, tank_height=1.8, dx=None, *, wall_model="dummy",
              rho0=1000.0, g=9.81, c0=None, alpha=0.02, t_end=None, dt=None, force_dt=False,
              shepard_every=30, delta_sph=True, kernel="gaussian", h_factor=None, max_neighbors=None,
              cell_capacity=None, skin=None, walls="rigid", wall=0.1, E=CONCRETE["E"], nu=CONCRETE["nu"],
              rho_s=CONCRETE["rho"], mesh_size=0.05, order=0, load_model="reaction", newmark_gamma=0.6):
    """Water column H x L [m] at the back of a tank ``tank_length`` x ``tank_height`` [m].

    dx defaults to H/50 (the paper's 50 x 100 particles); c0 to 10 sqrt(g H); t_end to
    t sqrt(g/H) = 7.5. ``wall_model``: "virtual" (paper, eq. 9) or "dummy" (Adami);
    ``kernel``: "gaussian" (the paper's, eq. 2), "wendland" or "cubic", at h = ``h_factor``
    dx (None: the kernel's, :data:`jaxfsi.sph.kernels.H_FACTORS`). ``walls="nmm"``
    (:func:`dam_break_elastic`): the tank is an NMM solid ``wall`` thick [m] (E [Pa], nu,
    rho_s [kg/m^3], concrete by default; mesh ``mesh_size``, cover ``order``, fixed on
    its outer bottom face) loaded by ``load_model``; its right wall's top displacement
    and root stress are recorded.
    """
    if walls not in ("rigid", "nmm"):
        raise ValueError(f"walls must be 'rigid' or 'nmm', got {walls!r}")
    dx = H / 50 if dx is None else dx
    for name, value in (("H", H), ("L", L), ("tank_length", tank_length),
                        ("tank_height", tank_height), ("dx", dx)):
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value}")
    if L > tank_length or H > tank_height:
        raise ValueError(f"the column {L} x {H} does not fit the tank {tank_length} x {tank_height}")
    c0 = 10.0 * math.sqrt(g * H) if c0 is None else c0
    t_ref = math.sqrt(H / g)
    t_end = 7.5 * t_ref if t_end is None else t_end
    sph = SPHOptions(kernel, h_factor, wall_model=wall_model, shepard_every=shepard_every,
                     delta_sph=delta_sph)
    margin = max(0.1 * tank_height, 1.5 * wall)
    params = Params(rho0=rho0, c0=c0, alpha=alpha, gravity=(0.0, -g))
    inner = np.array([[0.0, tank_height], [0.0, 0.0], [tank_length, 0.0], [tank_length, tank_height]])
    coupled = {"walls": [inner]}
    if walls == "nmm":
        root = (tank_length + 0.9 * wall, 0.1 * tank_height)
        material = elastic.Material(E=E, nu=nu, rho=rho_s, gravity=(0.0, -g))
        solid = tank_walls(tank_length, tank_height, wall, mesh_size, order, material, None, None,
                           newmark_gamma, probes=[("wall_top", (tank_length + 0.5 * wall, tank_height)),
                                                  ("wall_root", root)])
        coupled = {"walls": [], "solid": solid, "wetted": [inner], "interface": InterfaceOptions(load_model)}
    return make_scene(
        "dam-break" if walls == "rigid" else "dam-break-elastic", dx=dx,
        fluid=[rectangle(0.0, 0.0, L, H)], **coupled,
        lower=(-margin, -margin), upper=(tank_length + margin, tank_height + margin),
        params=params, initial_pressure=lambda x: column_pressure(x, H, L, rho0, g),
        v_ref=2.0 * math.sqrt(g * H), t_end=t_end, dt=dt, force_dt=force_dt, sph=sph,
        search=SearchOptions(skin, cell_capacity, max_neighbors),
        observers=(("p1", PressureProbe(((tank_length, P1_HEIGHT_OVER_H * H), (tank_length, HIGH_SENSOR)))),
                   ("front", SurgeFront(y0=0.0, band=3 * dx)),
                   ("run_up", RunUp(x0=tank_length, band=3 * dx))),
        metrics=_metrics, info={"H": H, "L": L, "g": g, "rho0": rho0,
                                "tank_length": tank_length, "tank_height": tank_height},
    )


def _metrics(scene, records, final, frames):
    H, g, rho0 = scene.get("H"), scene.get("g"), scene.get("rho0")
    t_star = np.asarray(records["t"]) * math.sqrt(g / H)
    p_star = np.asarray(records["p1"])[:, 0] / (rho0 * g * H)
    measured = reference.buchner_p1()
    rise_ref = reference.first_above(measured["t_star"], measured["p_star"], 0.3)
    rise = reference.first_above(t_star, p_star, 0.3)
    if rise is None:
        rise = (reference.Unavailable(f"the run ended at t* = {t_star[-1]:.3g}, before the measured rise at "
                                      f"t* = {rise_ref:.3g}") if t_star[-1] < rise_ref
                else reference.Unavailable("P1 never read more than 0.3 rho g H"))
    mean_ref = reference.window_mean(measured["t_star"], measured["p_star"], 3.0, 5.0)
    mean = reference.window_mean(t_star, p_star, 3.0, 5.0, time="t*")
    # The sensor's height in Buchner's report (0.16 m), where the solver reads 39 % low:
    # reported beside the acceptance figure (docs/validation.md, dam break).
    p_high = np.asarray(records["p1"])[:, 1] / (rho0 * g * H)
    mean_high = reference.window_mean(t_star, p_high, 3.0, 5.0, time="t*")
    run_up = np.asarray(records["run_up"])
    metrics = {
        "p1_rise_tstar": rise,
        "p1_rise_tstar_ref": rise_ref,
        "p1_rise_tstar_rel_error": reference.rel_error(rise, rise_ref),
        "p1_mean_3_5_pstar": mean,
        "p1_mean_3_5_pstar_ref": mean_ref,
        "p1_mean_3_5_pstar_rel_error": reference.rel_error(mean, mean_ref),
        "p_0p16m_mean_3_5_pstar": mean_high,
        "p_0p16m_mean_3_5_pstar_rel_error": reference.rel_error(mean_high, mean_ref),
        "wall_crossings": reference.wall_crossings(
            frames, (0.0, 0.0), (scene.get("tank_length"), np.inf)),
        "impact_height_m": (float(np.max(run_up)) if np.isfinite(np.max(run_up))
                            else reference.Unavailable("no water reached the right wall")),
    }
    every = max(len(t_star) // 4000, 1)
    front = np.asarray(records["front"])
    metrics.update(front_against_martin_moyce(np.asarray(records["t"]), front, scene.get("L"), g,
                                              scene.get("tank_length")))
    series = {
        "p1": {"t_star": t_star[::every].tolist(), "p_star": p_star[::every].tolist()},
        "front": {"t_star": t_star[::every].tolist(), "x_over_H": (front / H)[::every].tolist()},
        "run_up": {"t_star": t_star[::every].tolist(), "y_m": run_up[::every].tolist()},
    }
    if "solid_probes" in records:  # elastic walls: the right wall's top and root
        top = np.asarray(records["solid_probes"])[:, 0]
        root = np.asarray(records["solid_probe_stress"])[:, 1, 1]  # sigma_yy at the outer root
        metrics.update({"wall_top_ux_max_m": float(np.max(np.abs(top[:, 0]))),
                        "wall_root_sigma_yy_max_pa": float(np.max(root)),
                        "wall_root_sigma_yy_min_pa": float(np.min(root))})
        series["wall_displacement"] = {"t_s": np.asarray(records["t"])[::every].tolist(),
                                       "ux_m": top[::every, 0].tolist(), "uy_m": top[::every, 1].tolist(),
                                       "root_sigma_yy_pa": root[::every].tolist()}
    return metrics, series


def front_against_martin_moyce(t, front, L, g, tank_length):
    """Mean relative error of the surge front ``front`` [m] at times ``t`` [s] against Martin &
    Moyce (1952) at their measured times, in their units (column width a = L: t sqrt(g/a),
    x/a), over the points before the front reaches the far wall. Their column was twice as
    high as wide (n^2 = 2); the paper's is half as high (H/L = 0.5), so the comparison says
    how far the collapse's shape, not only the solver, is from theirs."""
    measured = reference.martin_moyce_front()
    t_a = t * math.sqrt(g / L)
    keep = (measured["x_star"] * L < tank_length) & (measured["t_star"] <= t_a[-1])
    ours = np.interp(measured["t_star"][keep], t_a, front / L)
    rel = np.abs(ours - measured["x_star"][keep]) / measured["x_star"][keep]
    none = reference.Unavailable("no measured point before the run's end and the far wall")
    return {"front_martin_moyce_rel_error": float(np.mean(rel)) if rel.size else none,
            "front_martin_moyce_points": int(rel.size)}


def dam_break_elastic(**kwargs):
    """The paper's dam break (5.2) in a tank of elastic NMM walls (:func:`dam_break` with
    ``walls="nmm"``: concrete 0.1 m thick by default, dummy particles moving with them,
    reaction loads)."""
    return dam_break(walls="nmm", **kwargs)


dam_break_elastic.__signature__ = inspect.signature(dam_break).replace(
    parameters=[p for name, p in inspect.signature(dam_break).parameters.items() if name != "walls"])
