"""What a run reports, on the host: its frames, its records by name and ``summary.json``'s
figures (sizes, timings, the guards' counts, the solid's CG report, the interface's
momentum and energy balance, a cracking solid's crack, the scene's own metrics).
"""

import math
import warnings
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .coupling import exchange
from .nmm import crack as crack_mod
from .nmm import topology
from .nmm.fracturing import CrackRecord
from .reference import Unavailable
from .scene import Scene
from .sph import eos


class Result(NamedTuple):
    """What :func:`jaxfsi.simulate` returns: the JSON-ready ``summary``, the ``final``
    state, ``frames`` (``(t, x, p, active)`` numpy snapshots of the fluid), ``records``
    (numpy arrays by name, every step: :func:`records_by_name`), ``solid_frames``
    (``(t, u, boundary)``: the solid's patch DOFs and, coupled, its boundary particles'
    x, normal, depth, size; None alone) and, where cracks grow, ``crack_frames`` (``(t,
    u, topology, cracks)``), all taken every ``save_every`` steps."""

    summary: dict
    final: object
    frames: list
    records: dict
    solid_frames: list = []
    crack_frames: list = []


class Frames:
    """The snapshots a run keeps, one call of :meth:`take` a chunk."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.fluid, self.solid, self.crack = [], [], []

    def take(self, params, state):
        scene, t = self.scene, float(state.t)
        if scene.fluid is not None:
            f = state.fluid
            p = eos.pressure(f.rho, params.rho0, params.c0)
            self.fluid.append((t, np.asarray(f.x), np.asarray(p), np.asarray(f.active)))
        if scene.solid is not None:
            boundary = None
            if scene.interface is not None:
                rows = exchange.virtual_rows(scene.interface, state.wall)
                boundary = tuple(np.asarray(a) for a in (rows.x, rows.normal, rows.depth, rows.size))
            self.solid.append((t, np.asarray(state.solid.motion.u), boundary))
        if scene.solid is not None and state.solid.fracture is not None:
            fs = jax.device_get(state.solid.fracture)
            self.crack.append((t, np.asarray(state.solid.motion.u), fs.topology, fs.cracks))


def records_by_name(scene: Scene, record) -> dict:
    """A run's stacked :class:`~jaxfsi.step.Record` (host arrays) by name: ``t``, each
    observer's, each solid probe's displacement NAME (n, 2) [m] and stress NAME_stress
    (n, 3) [Pa] (xx, yy, xy), all of them as ``solid_probes`` (n, P, 2) and
    ``solid_probe_stress`` (n, P, 3), the solid's CG report (``cg_iterations``,
    ``cg_residual``, ``cg_converged``, ``newton_residual``) and, alone, its ``energy``;
    coupled, the interface's ``solid_energy_change``, ``interface_work``, ``virtual_load``,
    ``interface_load`` and ``interface_reaction``; a crack's (:func:`crack_records`)."""
    out = {"t": record.t, **record.observers}
    solid = record.solid
    if solid is not None:
        for j, name in enumerate(scene.solid.structure.probe_names):
            out[name] = solid.probes[:, j]
            out[f"{name}_stress"] = solid.stress[:, j]
        info = solid.info
        out.update({"solid_probes": solid.probes, "solid_probe_stress": solid.stress,
                    "cg_iterations": info.cg_iterations,
                    "cg_residual": info.cg_residual, "cg_converged": info.converged,
                    "newton_residual": info.newton_residual})
        if solid.energy is not None:
            out["energy"] = solid.energy
    if record.interface is not None:
        r = record.interface
        out.update({"solid_energy_change": r.energy_change,
                    "interface_work": r.work, "virtual_load": r.virtual_load, "interface_load": r.load,
                    "interface_reaction": r.reaction})
    if solid is not None and solid.crack is not None:
        out.update(crack_records(solid.crack))
    return {name: np.asarray(value) for name, value in out.items()}


def crack_records(rec: CrackRecord) -> dict:
    """A cracking solid's records by name: ``crack_length`` [m], ``crack_opening`` [m],
    ``tension_fraction``, ``growth_events`` and, beside SPH, ``crack_penetration`` [m]."""
    out = {"crack_length": rec.length, "crack_opening": rec.opening, "tension_fraction": rec.tension_fraction,
           "growth_events": rec.events}
    if rec.penetration is not None:
        out["crack_penetration"] = rec.penetration
    return {name: np.asarray(value) for name, value in out.items()}


def cg_report(converged, residual, iterations):
    """``(all converged, metrics)`` of a run's per-step CG records (host arrays); a missed
    tolerance is a warning naming the first step that missed it."""
    ok = bool(np.all(converged))
    if not ok:
        k = int(np.argmin(converged))
        warnings.warn(f"a CG solve missed its tolerance at step {k + 1} (relative residual "
                      f"{float(residual[k]):.3g} after {int(iterations[k])} iterations)", stacklevel=5)
    return ok, {"cg_iterations_max": int(np.max(iterations)), "cg_residual_max": float(np.max(residual))}


def energy_balance(records):
    """The solid's energy against the work the fluid did on it: the gain E(t) - E(0) of
    its energy with the fluid layer it carries (:func:`jaxfsi.nmm.step.carried_energy`)
    [J/m], the work W(t) of the load each step solved with (the fluid's plus the
    added-mass term; the two ends of a step weighted (1 - gamma, gamma)), and the largest
    excess max_t (E - E(0) - W) over the largest |W| (<= 0: the solid does not create
    energy; a discrete balance, so to the step's truncation, not to round-off)."""
    gain = np.cumsum(records["solid_energy_change"])
    work = np.cumsum(records["interface_work"])
    scale = max(float(np.max(np.abs(work))), 1e-300)
    return {"solid_energy_gain_max_j": float(np.max(gain)), "interface_work_j": float(work[-1]),
            "solid_energy_excess_over_work_rel": float(np.max(gain - work)) / scale}


def solid_intrusions(scene: Scene, frames, solid_frames):
    """The most active fluid particles found inside the solid in any saved frame: on the
    solid's side of the nearest foot of a boundary particle on the deformed wetted
    boundary (within a kernel support of it; crack-face particles where they are open)
    and under that foot's piece of the face (within 0.6 spacings of it along the face:
    feet stand at most a spacing apart, so a point under a face is within half a spacing
    of one; a point past the end of a wetted polyline, over an unwetted edge, is not
    under it), unless the particle stands in front of another face, over one of its feet
    (within a spacing of it along the face): beside a corner of the body, in an open
    crack, the nearest foot may be on the next face."""
    S = scene.fluid.structure
    support, spacing = S.kernel.support * S.h, S.dx
    worst = 0
    for (_, x, _, active), (_, _, (wall_x, normal, depth, size)) in zip(frames, solid_frames):
        acting = size > 0
        foot, normal = (wall_x + depth[:, None] * normal)[acting], normal[acting]
        x = x[active]
        for rows in np.array_split(np.arange(len(x)), max(len(x) // 512, 1)):
            d = x[rows, None, :] - foot[None]
            dist = np.sum(d * d, axis=2)
            height = np.sum(d * normal[None], axis=2)  # in front of each foot's face (> 0)
            near = np.argmin(dist, axis=1)
            at = np.arange(len(rows))
            h = height[at, near]
            under = dist[at, near] - h**2 <= (0.6 * spacing) ** 2
            behind = (dist[at, near] < support**2) & (h < -1e-9 * support) & under
            over_a_face = np.any((height >= 0) & (height < support) & (dist - height**2 < spacing**2), axis=1)
            worst = max(worst, int(np.sum(behind & ~over_a_face))) if len(rows) else worst
    return worst


def crack_summary(scene: Scene, rec: CrackRecord, fracture, summary, records, recompiles):
    """A cracking run's metrics and series (``summary.json``'s crack keys), after the
    capacities are checked (a :class:`~jaxfsi.errors.CapacityError` naming the one
    that overflowed); ``fracture``: the final state's."""
    solid = scene.solid
    fs = jax.device_get(fracture)
    crack_mod.check(fs.cracks)
    topology.check(fs.topology, solid.elements.shape[0] - solid.cover.n_elements,
                   solid.structure.n_patches - solid.cover.n_patches)
    if rec.penetration is not None:
        summary["metrics"]["crack_penetration_max_m"] = float(np.max(rec.penetration))
    first = float(fs.first_growth)
    S = solid.structure
    c = fs.cracks
    used = np.asarray(c.owner) == 0
    path = np.asarray(c.segments)[used]
    path = np.concatenate([path[:, 0], path[-1:, 1]]) if len(path) else np.zeros((0, 2))
    summary["metrics"].update({
        "crack_length_m": float(rec.length[-1]), "tension_fraction": float(rec.tension_fraction[-1]),
        "crack_end_x_m": float(c.tip[0, 0]), "crack_end_y_m": float(c.tip[0, 1]),
        "growth_events": int(np.sum(rec.events)), "time_first_growth_s": first if first >= 0 else None,
        "load_factor_first_growth": S.load_factor(first) if first >= 0 and S.load_ramp else None,
        "n_recompiles": int(recompiles)})
    summary["series"].update({
        "crack": {"x": path[:, 0].tolist(), "y": path[:, 1].tolist()},
        "crack_length": {"t": np.asarray(records["t"]).tolist(), "length_m": np.asarray(rec.length).tolist(),
                         "opening_m": np.asarray(rec.opening[:, 0]).tolist()}})


def _fluid_entries(scene: Scene, state, n_steps, run_s):
    S = scene.fluid.structure
    excluded = state.status.excluded_by_cause()
    if sum(excluded.values()) > 0.01 * S.n_fluid:
        warnings.warn(f"{sum(excluded.values())} of {S.n_fluid} fluid particles were excluded ({excluded})",
                      stacklevel=4)
    nbr = state.fluid.neighbors
    return {"n_virtual": S.n_wall, "dt_bound_s": scene.dt_bound,
            "particle_steps_per_s": S.n_fluid * n_steps / run_s,
            "excluded": excluded, "neighbor_builds": int(nbr.n_builds),
            "capacities": {"cell_capacity": S.spec.cell_capacity, "max_neighbors": S.spec.max_neighbors,
                           "wet_capacity": S.spec.wet_capacity, "max_cell_seen": int(nbr.max_cell),
                           "max_neighbors_seen": int(nbr.max_count), "wet_rows_seen": int(nbr.max_wet)}}


def _solid_entries(scene: Scene, records):
    solid = scene.solid
    converged, cg_metrics = cg_report(records["cg_converged"], records["cg_residual"],
                                      records["cg_iterations"])
    entries = {"n_patches": solid.cover.n_patches, "n_elements": solid.cover.n_elements,
               "n_dof": solid.cover.n_patches * solid.structure.model.dofs_per_patch,
               "cg_converged": converged,
               "capacity": {"patches": solid.structure.n_patches, "elements": int(solid.elements.shape[0])},
               "cover_order": solid.structure.model.order}
    return entries, cg_metrics


def _interface_metrics(scene: Scene, records, frames: Frames):
    """The momentum balance across the interface: mean |sum of the loads on the solid -
    sum of the reactions of the fluid's pair forces| over the mean |sum of the reactions|
    (0 to round-off for the "reaction" model); the energy balance; intrusions."""
    gap = np.linalg.norm(records["interface_load"] - records["interface_reaction"], axis=1)
    size = np.linalg.norm(records["interface_reaction"], axis=1)
    metrics = {"interface_force_imbalance_rel": float(np.mean(gap) / max(np.mean(size), 1e-300))}
    metrics.update(energy_balance(records))
    metrics["solid_intrusions"] = solid_intrusions(scene, frames.fluid, frames.solid)
    return metrics


def strict(value):
    """``value`` as strict JSON data: numpy scalars and arrays as numbers and lists, tuples
    as lists, a non-finite float as null (never NaN or Infinity)."""
    if isinstance(value, dict):
        return {str(k): strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if isinstance(value, np.ndarray | jax.Array):
        return strict(np.asarray(value).tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def available(metrics: dict) -> tuple[dict, dict]:
    """``(metrics, unavailable)``: an :class:`~jaxfsi.reference.Unavailable` or non-finite
    metric becomes None, its reason in ``unavailable``."""
    out, why = {}, {}
    for key, value in metrics.items():
        if isinstance(value, Unavailable):
            out[key], why[key] = None, value.reason
        elif isinstance(value, float | np.floating) and not math.isfinite(value):
            out[key], why[key] = None, f"not finite ({value})"
        else:
            out[key] = value
    return out, why


def sizes(scene: Scene, state, *, n_steps, compile_s, run_s, provenance: dict, recompiles=0):
    """``summary.json``'s entries that need no record: the sizes, step, end, timings, the
    fluid's guards and capacities, and ``"run"``: ``provenance``
    (:func:`jaxfsi.provenance.record`)."""
    dtype = state.t.dtype
    out = {"scene": scene.name, "precision": "float64" if dtype == jnp.float64 else "float32",
           "n_fluid": scene.n_fluid, "n_virtual": 0, "n_patches": 0, "n_elements": 0, "n_steps": n_steps,
           "dt_s": scene.dt, "t_end_s": float(state.t), "compile_s": compile_s, "run_s": run_s,
           "particle_steps_per_s": 0.0, "finite": True, "metrics": {}, "series": {}, "unavailable": {},
           "run": provenance}
    if scene.fluid is not None:
        out.update(_fluid_entries(scene, state, n_steps, max(run_s, 1e-300)))
    return strict(out)


def summary(scene: Scene, state, record, frames: Frames, *, recompiles, **run):
    """``(summary, records)`` of a finished run: ``summary.json``'s figures (:func:`sizes`
    and what the records give) and the records by name (:func:`records_by_name`)."""
    records = records_by_name(scene, record)
    out = sizes(scene, state, recompiles=recompiles, **run)
    if scene.solid is not None:
        entries, cg_metrics = _solid_entries(scene, records)
        out.update(entries)
        out["metrics"].update(cg_metrics)
    if scene.interface is not None:
        out["load_model"] = scene.interface.load_model.name
        out["metrics"].update(_interface_metrics(scene, records, frames))
    if scene.solid is not None and state.solid.fracture is not None:
        crack_summary(scene, record.solid.crack, state.solid.fracture, out, records, recompiles)
    if scene.metrics is not None:
        metrics, series = scene.metrics(scene, records, state, frames.fluid or frames.solid)
        out["metrics"].update(metrics)
        out["series"].update(series)
    out["metrics"], out["unavailable"] = available(out["metrics"])
    return strict(out), records
