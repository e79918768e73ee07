"""The one driver: every scene, whatever parts it has, runs through :func:`rollout` (pure,
differentiable) or :func:`simulate` (the host loop: compiled chunks, checks, progress,
frames, summary). It knows no physics: the parts' steppers are composed in
:mod:`jaxfsi.step`.
"""

import math
import sys
import time
from collections.abc import Callable
from typing import NamedTuple

import jax
import numpy as np

from . import compiles, errors
from . import params as params_mod
from . import step as step_mod
from . import summary as summary_mod
from .nmm.elastic import Material
from .params import Params
from .scan import checkpointed_scan
from .scene import Parts, Scene
from .sph import neighbors
from .summary import Frames, Result


def rollout(scene: Scene, params: Params | Material | None, n_steps: int, state: step_mod.State | None = None,
            *, chunk: int | None = None, record_every: int = 1,
            checkpoint: bool = True) -> tuple[step_mod.State, step_mod.Record]:
    """Pure, differentiable run of ``n_steps`` steps: ``(final_state, records)``.

    ``params``: the scene's tree (None: its defaults), checked against it (structure on
    the host; ranges on concrete values, or guarded by ``eqx.error_if`` when traced).
    ``records``: the :class:`~jaxfsi.step.Record` of every ``record_every``-th step,
    stacked on axis 0. Reverse mode keeps one state per checkpointed ``chunk`` of steps
    (:func:`jaxfsi.scan.checkpointed_scan`; ``checkpoint=False``: every step's). Usable
    under ``jax.jit``, ``jax.grad``, ``jax.jvp`` and ``jax.vmap`` over params (with
    ``scene`` closed over); no host checks happen here: read ``state.status``.
    """
    params = params_mod.checked(scene.params, params)
    constants = step_mod.init(scene, params)
    state = step_mod.initial_state(scene, params, constants) if state is None else state
    parts = scene.parts
    return checkpointed_scan(lambda s: step_mod.step(parts, params, constants, s), state, n_steps,
                             chunk=chunk, record_every=record_every, checkpoint=checkpoint)


def _chunk(parts: Parts, params, constants, state, n: int):
    return jax.lax.scan(lambda s, _: step_mod.step(parts, params, constants, s), state, None, length=n)


_EXECUTABLES = {}


def clear_compiled() -> None:
    """Forget every compiled chunk (and JAX's own caches): the memory a long-lived process
    that has run many scenes holds in compiled code."""
    _EXECUTABLES.clear()
    jax.clear_caches()


def compiled_chunk(parts: Parts, n: int, params, constants, state):
    """The compiled chunk of ``n`` steps for these parts and argument shapes, compiled once
    and reused (new parameter values never recompile). Returns ``(executable, compile_s)``
    with compile_s = 0 when it was already compiled; call it as ``executable(parts,
    params, constants, state)``."""
    args = (parts, params, constants, state)
    key = (n, jax.tree.structure(args), tuple((a.shape, a.dtype) for a in jax.tree.leaves(args)))
    if key in _EXECUTABLES:
        return _EXECUTABLES[key], 0.0
    t0 = time.perf_counter()
    executable = jax.jit(_chunk, static_argnums=4).lower(*args, n).compile()
    _EXECUTABLES[key] = executable
    return executable, time.perf_counter() - t0


class Chunk(NamedTuple):
    """A scene's compiled chunk of steps: ``run(state) -> (state, records)``, the seconds
    its compilation took (0: it was compiled before) and the state at t = 0."""

    run: Callable
    compile_s: float
    state: step_mod.State


def compiled(scene: Scene, params, n: int) -> Chunk:
    """The scene's :class:`Chunk` of ``n`` steps under ``params`` (checked), its run's
    constants and initial state built once (:func:`jaxfsi.step.start`)."""
    params = params_mod.checked(scene.params, params)
    parts = scene.parts
    constants, state = jax.jit(step_mod.start)(scene, params)  # compiled once, not op by op
    executable, compile_s = compiled_chunk(parts, n, params, constants, state)
    return Chunk(lambda s: executable(parts, params, constants, s), compile_s, state)


def check(scene: Scene, state: step_mod.State) -> None:
    """Raise on the host if the run blew up (:class:`~jaxfsi.errors.SimulationError`,
    naming the causes, the step and the time) or a neighbour capacity overflowed
    (:class:`~jaxfsi.errors.CapacityError`, naming the capacity)."""
    status = state.status
    bits = int(status.nonfinite)
    if bits:
        lost = ""
        if scene.fluid is not None:
            S = scene.fluid.structure
            excluded = status.excluded_by_cause()
            lost = (f"more than {S.max_excluded_fraction:.0%} of the fluid excluded "
                    f"({sum(excluded.values())} of {S.n_fluid} by step {int(state.step)}: {excluded})")
        step = int(status.nonfinite_step)
        raise errors.SimulationError(f"{errors.describe(bits, lost)} at step {step} "
                                     f"(t = {step * scene.dt:.6g} s) in scene {scene.name!r}")
    if scene.fluid is None:
        return
    try:
        neighbors.check(scene.fluid.structure.spec, state.fluid.neighbors)
    except errors.CapacityError as err:
        step = int(status.overflow_step) if int(status.overflow_step) >= 0 else int(state.step)
        raise errors.CapacityError(f"scene {scene.name!r} at step {step}: {err}") from None


def steps(scene: Scene, t_end: float | None = None, n_steps: int | None = None) -> tuple[int, int]:
    """``(n_steps, chunk)``: the steps to ``t_end`` [s] (default the scene's) or ``n_steps``,
    rounded up to whole chunks of ``save_every`` steps; a static solid: its one solve."""
    if scene.fluid is None and scene.solid.structure.scheme is None:
        return 1, 1
    if n_steps is None:
        t_end = scene.t_end if t_end is None else t_end
        if not t_end > 0:
            raise ValueError(f"t_end must be positive, got {t_end}")
        n_steps = int(math.ceil(t_end / scene.dt - 1e-9))
    elif n_steps < 1:
        raise ValueError(f"n_steps must be positive, got {n_steps}")
    chunk = min(scene.save_every, n_steps)
    return int(math.ceil(n_steps / chunk)) * chunk, chunk


def _progress(done, total, t, rate):
    bar = "#" * int(30 * done / total)
    sys.stderr.write(f"\r[{bar:<30}] {100 * done / total:5.1f}%  step {done}/{total}  "
                     f"t = {t:.4f} s  {rate:.3g} particle-steps/s")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def simulate(scene: Scene, *, t_end: float | None = None, n_steps: int | None = None,
             params: Params | Material | None = None, progress: bool | None = None) -> Result:
    """Run ``scene`` to ``t_end`` [s] (default the scene's) or for ``n_steps`` steps.

    Compiles one chunk of ``scene.save_every`` steps once and calls it until done
    (rounding the step count up to whole chunks), checking after every chunk for blow-up
    (:class:`~jaxfsi.errors.SimulationError`) and capacity overflow
    (:class:`~jaxfsi.errors.CapacityError`). Exclusions above 1 % of the fluid and a CG
    solve that missed its tolerance give warnings.
    """
    params = params_mod.checked(scene.params, params)
    n_steps, chunk = steps(scene, t_end, n_steps)
    progress = sys.stderr.isatty() if progress is None else progress
    run, compile_s, state = compiled(scene, params, chunk)
    frames = Frames(scene)
    frames.take(params, state)
    records = []
    t0 = time.perf_counter()
    with compiles.counting() as recompiles:
        for k in range(n_steps // chunk):
            state, rec = run(state)
            check(scene, state)
            records.append(jax.device_get(rec))
            frames.take(params, state)
            if progress:
                el = time.perf_counter() - t0
                _progress((k + 1) * chunk, n_steps, float(state.t), scene.n_fluid * (k + 1) * chunk / el)
    run_s = time.perf_counter() - t0
    record = jax.tree.map(lambda *r: np.concatenate(r), *records)
    summary, by_name = summary_mod.summary(scene, state, record, frames, n_steps=n_steps, compile_s=compile_s,
                                           run_s=run_s, recompiles=recompiles[0])
    return Result(summary, state, frames.fluid, by_name, frames.solid, frames.crack)
