"""Built-in calibration cases (``jaxfsi calibrate CASE``): a scene, the parameter to fit,
the sensor whose record the fit matches, and the record, made by the solver at the
scene's own values ("synthetic": the start is a factor off the true value) or measured
(Antoci et al.'s elastic gate)."""

import dataclasses
import functools
import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import params as params_mod
from . import reference, scenes
from .calibrate import calibrate, record_loss, sensor_record


@dataclasses.dataclass(frozen=True)
class Case:
    """``build()`` the scene; fit ``parameter`` to the record of ``sensor(final, records)``
    over ``n_steps`` steps (recorded every ``record_every``); ``measured(end)``: the
    measurement's (times, values) in (0, end] [s], which the record is interpolated to
    (None: synthetic, the record made at the scene's values); ``bounds``: (lo, hi) the fit
    stays inside (None: any positive value); ``mode``: how the gradient is taken
    (:func:`jaxfsi.calibrate.calibrate`)."""

    name: str
    build: Callable
    parameter: str
    n_steps: int
    sensor: Callable
    record_every: int = 1
    measured: Callable | None = None
    description: str = ""
    bounds: tuple | None = None
    mode: str = "reverse"


def _tip(final, records):
    return records.solid.probes[:, 0, 1]


def solid_probe(final, records):
    """The first solid probe's displacement (n, 2) [m] of a run's records."""
    return records.solid.probes[:, 0, :]


def _midspan(final, records):
    return records.solid.probes[:, 0, 1]


def _p1(final, records):
    return records.observers["p1"][:, 0]


def _gate_scene(dx=0.005):
    return scenes.elastic_gate(dx=dx)


def antoci_record(end):
    """Antoci et al.'s measured gate-tip displacement ``(t [s], (ux, uy) [m])`` up to ``end`` [s]."""
    ref = reference.antoci_gate()
    inside = (ref["t_s"] > 0) & (ref["t_s"] <= end)
    return ref["t_s"][inside], np.stack([ref["ux_m"][inside], ref["uy_m"][inside]], axis=1)


def at_times(sensor, record_times, times):
    """``sensor`` interpolated in time (linearly) from the record's times to ``times``."""
    record_times, times = jnp.asarray(record_times), jnp.asarray(times)

    def at(final, records):
        values = sensor(final, records)
        return jax.vmap(lambda c: jnp.interp(times, record_times, c), in_axes=1, out_axes=1)(values)

    return at


CASES = {
    "cantilever": Case(
        "cantilever", lambda: scenes.cantilever(mesh_size=0.05, dynamic=True, from_rest=True, periods=1,
                                                steps_per_period=50),
        "E", 50, _tip, description="the steel cantilever's tip deflection over one period of its swing "
                                   "under a load applied at t = 0"),
    "hydrostatic-plate": Case(
        "hydrostatic-plate", lambda: scenes.hydrostatic_plate(dx=0.1, water=1.0, kernel="wendland"),
        "solid.E", 200, _midspan, description="the plate's mid-span deflection over 200 coupled steps "
                                              "(0.14 s) under 1 m of water"),
    "elastic-gate": Case(
        "elastic-gate", _gate_scene, "solid.E", 0, solid_probe, record_every=20,
        description="the gate tip's displacement over its first 0.05 s (dx 5 mm)"),
    "dam-break": Case(
        "dam-break", lambda: scenes.dam_break(H=0.3, L=0.3, tank_length=0.45, tank_height=0.6, dx=0.015,
                                              t_end=0.5, kernel="wendland"), "c0", 0, _p1,
        record_every=10, description="the P1 pressure history over 0.5 s of a short dam break: a 0.3 m "
                                     "square column 0.15 m from the wall, H/20"),
    "antoci-gate": Case(
        "antoci-gate", lambda: _gate_scene(dx=0.0025), "solid.E", 0, solid_probe, record_every=20,
        measured=antoci_record,
        description="the gate tip's displacement at the measured times in [0, 0.045] s (the first "
                    "measured point, 0.043 s, and the start) against Antoci et al.'s measurement (dx "
                    "2.5 mm): past ~0.045 s the run's record is not a smooth function of E (the jet "
                    "under the opening gate), and its gradient is no guide (docs/gradients.md)",
        # above 0.85 x 7.8 MPa (below it the coarse gate's coupling blows up), around the literature's
        # 7.8-12 MPa: every trial of the line search runs
        bounds=(0.85 * 7.8e6, 2.0 * 7.8e6), mode="forward"),
}
#: end times [s] of the cases whose step count follows from their scene's dt
_WINDOWS = {"elastic-gate": 0.05, "dam-break": 0.5, "antoci-gate": 0.045}


@functools.lru_cache(maxsize=8)
def problem(name: str):
    """``(case, scene, step count, the scene's value of the parameter, compiled record
    (params -> sensor values), target record, loss)``, built once a process (a second
    start reuses the compiled iteration)."""
    if name not in CASES:
        raise ValueError(f"unknown case {name!r}; the cases are: {', '.join(CASES)}")
    case = CASES[name]
    scene = case.build()
    every = case.record_every
    n_steps = case.n_steps or int(math.ceil(_WINDOWS[name] / scene.dt / every)) * every
    value = float(np.asarray(params_mod.get(scene.params, case.parameter)).reshape(-1)[0])
    sensor = case.sensor
    if case.measured is not None:
        sample_times, target = case.measured(n_steps * scene.dt)
        record_times = scene.dt * every * np.arange(1, n_steps // every + 1)
        sensor = at_times(sensor, record_times, sample_times)
    record = sensor_record(scene, n_steps, sensor, record_every=every)
    simulated = jax.jit(lambda p: record(p)[0])
    target = simulated(scene.params) if case.measured is None else jnp.asarray(target, jnp.result_type(float))
    loss = record_loss(scene, n_steps, sensor, target, record_every=every)
    return case, scene, n_steps, value, simulated, target, loss


def run(name: str, start_factor: float = 0.5, *, max_iterations: int = 30, callback=None) -> dict:
    """Run case ``name`` from ``start_factor`` times the scene's value (synthetic cases: the
    true one; measured: the literature's): the fields of ``calibration.json``."""
    if not start_factor > 0:
        raise ValueError(f"the start factor must be positive, got {start_factor}")
    case, scene, n_steps, truth, simulated, target, loss = problem(name)
    bounds = None if case.bounds is None else {case.parameter: case.bounds}
    result = calibrate(loss, scene.params, case.parameter, start={case.parameter: start_factor * truth},
                       bounds=bounds, max_iterations=max_iterations, mode=case.mode, callback=callback)
    final = result.final[case.parameter]
    out = {"case": name, "description": case.description, "parameter": case.parameter,
           "true": None if case.measured else truth, "initial": result.initial[case.parameter],
           "final": final, "rel_error": None if case.measured else abs(final - truth) / truth,
           "iterations": result.iterations, "stopped_by": result.reason, "n_steps": n_steps,
           "dt_s": scene.dt, "record_every": case.record_every, "bounds": case.bounds, "gradient": case.mode,
           "history": [{"iteration": h["iteration"], "loss": h["loss"], "value": h["values"][case.parameter],
                        "grad_norm": h["grad_norm"]} for h in result.history]}
    if case.measured is not None:
        def rms(params):
            return float(jnp.sqrt(jnp.mean((simulated(params) - target) ** 2)))

        out.update({"literature_value": truth, "literature_range_pa": [7.8e6, 12.0e6],
                    "measured_times_s": [float(t) for t in case.measured(n_steps * scene.dt)[0]],
                    "measured_rms_m": float(jnp.sqrt(jnp.mean(target ** 2))),
                    "rms_error_before_m": rms(params_mod.replace(scene.params, case.parameter, truth)),
                    "rms_error_after_m": rms(result.params)})
    return out
