"""The one driver: every scene, whatever parts it has, runs through :func:`rollout` (pure,
differentiable) or :func:`simulate` (the host loop: compiled chunks, checks, progress,
frames, summary). It knows no physics: the parts' steppers are composed in
:mod:`jaxfsi.step`.
"""

import dataclasses
import functools
import math
import time
import warnings
from collections.abc import Callable
from typing import NamedTuple

import jax
import numpy as np

from . import compiles, errors, provenance, stops
from . import step as step_mod
from . import summary as summary_mod
from .io import checkpoint, folder
from .nmm.elastic import Material
from .params import Params
from .progress import Progress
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
    params = scene.checked(params)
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
    its compilation took (0: it was compiled before), the state at t = 0 and the run's
    constants (:func:`jaxfsi.step.init`)."""

    run: Callable
    compile_s: float
    state: step_mod.State
    constants: step_mod.Constants


def compiled(scene: Scene, params, n: int) -> Chunk:
    """The scene's :class:`Chunk` of ``n`` steps under ``params`` (checked), its run's
    constants and initial state built once (:func:`jaxfsi.step.start`)."""
    params = scene.checked(params)
    parts = scene.parts
    constants, state = jax.jit(step_mod.start)(scene, params)  # compiled once, not op by op
    executable, compile_s = compiled_chunk(parts, n, params, constants, state)
    return Chunk(lambda s: executable(parts, params, constants, s), compile_s, state, constants)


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


def steps(scene: Scene, t_end: float | None = None, n_steps: int | None = None) -> tuple[Scene, int, int]:
    """``(scene, n_steps, chunk)``: the steps to ``t_end`` [s] (default the scene's) or
    ``n_steps``, in chunks of ``save_every`` steps (the last one shorter where they do not
    divide). Run to a ``t_end`` that is not a whole number of steps, the scene comes back
    with its dt lowered (by less than dt / n_steps, so still inside its stability bound)
    to reach ``t_end`` exactly. A static solid: its one solve."""
    if scene.fluid is None and scene.solid.structure.scheme is None:
        return scene, 1, 1
    if not scene.dt > 0:
        raise ValueError(f"the solid scene {scene.name!r} has no dt: give make_solid_scene a dt (and "
                         "t_end) to run it alone (coupled, it steps with the fluid)")
    if n_steps is None:
        t_end = scene.t_end if t_end is None else t_end
        if not t_end > 0:
            raise ValueError(f"t_end must be positive, got {t_end}")
        n_steps = int(math.ceil(t_end / scene.dt - 1e-9))
        if abs(n_steps * scene.dt - t_end) > 1e-12 * t_end:
            scene = dataclasses.replace(scene, dt=t_end / n_steps)
    elif n_steps < 1:
        raise ValueError(f"n_steps must be positive, got {n_steps}")
    return scene, n_steps, min(scene.save_every, n_steps)


def chunks(n_steps: int, chunk: int) -> list[int]:
    """The step counts of a run's chunks: whole chunks, then the remainder."""
    return [chunk] * (n_steps // chunk) + ([n_steps % chunk] if n_steps % chunk else [])


def simulate(scene: Scene, *, t_end: float | None = None, n_steps: int | None = None,
             params: Params | Material | None = None, progress: bool | None = None,
             out=None, vtk: bool = False, checkpoint_every: float | None = None,
             command: list[str] | None = None) -> Result:
    """Run ``scene`` to ``t_end`` [s] (default the scene's; reached exactly, see
    :func:`steps`) or for ``n_steps`` steps.

    Compiles one chunk of ``scene.save_every`` steps once (and a shorter last one where
    they do not divide the run) and calls it until done, checking after every chunk for
    blow-up (:class:`~jaxfsi.errors.SimulationError`) and capacity overflow
    (:class:`~jaxfsi.errors.CapacityError`); SIGINT and SIGTERM stop it at the end of
    the chunk in flight (:class:`~jaxfsi.errors.Stopped`). Each of these carries
    ``result``, the run to its last good chunk, its summary's ``"stopped"`` naming the
    cause, step and time. ``out``: a folder the run is written to as it goes
    (:mod:`jaxfsi.io.folder`), with ParaView files if ``vtk`` (:mod:`jaxfsi.io.vtk`) and
    a checkpoint every ``checkpoint_every`` [s] of simulated time (:func:`resume`);
    ``command``: the command line the summary records (None: ``sys.argv``);
    ``progress``: shown on stderr (:class:`~jaxfsi.progress.Progress`: None a bar on a
    terminal only, True log lines too, False nothing). Exclusions above 1 % of the fluid
    and a CG solve that missed its tolerance give warnings.
    """
    params = scene.checked(params)
    asked = None if n_steps is not None else scene.t_end if t_end is None else t_end
    if checkpoint_every is not None and (out is None or not checkpoint_every > 0):
        raise ValueError(f"checkpoint_every must be positive and needs out, got {checkpoint_every} and {out}")
    scene, n_steps, chunk = steps(scene, t_end, n_steps)
    meta = {"t_end_s": asked, "n_steps": n_steps, "vtk": vtk, "checkpoint_every_s": checkpoint_every}
    return _Run(scene, params, n_steps, chunk, out, vtk, meta, command).go(progress)


def resume(out, scene: Scene, *, progress: bool | None = None, command: list[str] | None = None) -> Result:
    """Continue the run written to ``out`` from its last checkpoint, to the end it was
    given; ``scene``: the scene it was run with (``jaxfsi resume`` rebuilds a built-in
    one from the checkpoint's record). Ends bitwise where the run uninterrupted ends."""
    meta = checkpoint.meta(out)
    t_end, n_steps = meta["t_end_s"], None if meta["t_end_s"] is not None else meta["n_steps"]
    scene, n_steps, chunk = steps(scene, t_end, n_steps)
    if n_steps != meta["n_steps"]:
        raise ValueError(f"{out}: the checkpointed run had {meta['n_steps']} steps, this scene {n_steps}")
    run = _Run(scene, scene.checked(None), n_steps, chunk, out, meta["vtk"], meta, command)
    return run.go(progress, resumed=True)


class _Run:
    """One run's host loop: the compiled chunks, what it keeps (frames, records) and
    writes (the folder, checkpoints), the checks after each chunk and the summary."""

    def __init__(self, scene, params, n_steps, chunk, out, vtk, meta, command):
        self.params, self.n_steps, self.chunk, self.out, self.meta = params, n_steps, chunk, out, meta
        meta["run"] = provenance.record(scene, t_end=meta["t_end_s"], n_steps=n_steps, dt=scene.dt,
                                        command=command)
        self.compile_s, self.raised = 0.0, list(meta.get("capacity_raised", []))
        self.start_spec = None if scene.fluid is None else scene.fluid.structure.spec
        if meta.get("capacities"):  # raised by the run before its checkpoint
            scene = _with_capacities(scene, meta["capacities"])
        self.compile(scene)
        self.frames, self.records, self.vtk = Frames(scene), [], vtk
        every = meta["checkpoint_every_s"]
        self.checkpoint_chunks = None if every is None else max(int(round(every / (chunk * scene.dt))), 1)

    def compile(self, scene):
        """The scene's compiled chunks (with the shorter last one), its initial state."""
        self.scene = scene
        run, compile_s, self.state0, constants = compiled(scene, self.params, self.chunk)
        self.runs = {self.chunk: run}
        tail = self.n_steps % self.chunk
        if tail:
            executable, tail_s = compiled_chunk(scene.parts, tail, self.params, constants, self.state0)
            self.runs[tail] = functools.partial(executable, scene.parts, self.params, constants)
            compile_s += tail_s
        self.compile_s += compile_s

    def widen(self, state, failed, changes):
        """After a neighbour capacity overflowed in the chunk from ``state`` (ending in
        ``failed``): the capacities raised by ``changes`` (:func:`jaxfsi.sph.neighbors.raised`),
        said in a warning and kept for the summary, the chunks recompiled, and ``state``
        with its neighbour lists padded to them, to run the chunk again."""
        step = int(failed.status.overflow_step)
        for name, (old, new) in changes.items():
            self.raised.append({"capacity": name, "from": old, "to": new, "step": step,
                                "t_s": step * self.scene.dt, "rerun_from_step": int(state.step)})
            warnings.warn(f"{name}={old} was too small at step {step}: raised to {new}, the chunk from step "
                          f"{int(state.step)} run again", stacklevel=2)
        capacities = {**self.meta.get("capacities", {}), **{name: new for name, (_, new) in changes.items()}}
        self.meta["capacity_raised"], self.meta["capacities"] = self.raised, capacities
        self.compile(_with_capacities(self.scene, capacities))
        spec = self.scene.fluid.structure.spec
        fluid = state.fluid._replace(neighbors=neighbors.padded(spec, state.fluid.neighbors,
                                                                self.scene.fluid.structure.n_fluid))
        return state._replace(fluid=fluid)

    def keep(self, writer, state, rec=None):
        self.frames.take(self.params, state)
        if writer is not None:
            writer.frame(state)
        if rec is not None:
            self.records.append(rec)
            if writer is not None:
                writer.records(summary_mod.records_by_name(self.scene, rec))

    def start(self, resumed: bool):
        """``(writer, state, chunks done, steps done)``: at t = 0 (its frame kept), or
        from the checkpoint in ``out``."""
        if not resumed:
            writer = None if self.out is None else folder.Writer(self.out, self.scene, self.params,
                                                                 vtk=self.vtk)
            self.keep(writer, self.state0)
            return writer, self.state0, 0, 0
        c = checkpoint.read(self.out, self.state0, self.params, self.frames)
        self.params, self.records = c.params, c.records
        kept = (c.chunks_done + 1, c.chunks_done)  # the frames (with t = 0's) and records written
        writer = folder.Writer(self.out, self.scene, self.params, vtk=self.vtk, kept=kept)
        return writer, c.state, c.chunks_done, c.steps_done

    def go(self, progress, resumed=False) -> Result:
        """Run the chunks left, check and keep each, checkpoint where due; the result (or
        the failure carrying it, raised)."""
        scene = self.scene
        writer, state, first, done = self.start(resumed)
        failure = failed = None
        shown = Progress(self.n_steps, scene.n_fluid, progress)
        t0 = time.perf_counter()
        with compiles.counting() as recompiles, stops.trapped() as caught:
            for k, n in enumerate(chunks(self.n_steps, self.chunk)[first:], start=first):
                new, rec = self.runs[n](state)
                while _overflowed(new) and (changes := neighbors.raised(
                        self.scene.fluid.structure.spec, new.fluid.neighbors, self.start_spec)):
                    state = self.widen(state, new, changes)
                    new, rec = self.runs[n](state)
                scene = self.scene
                try:
                    check(scene, new)
                except (errors.SimulationError, errors.CapacityError) as err:
                    failure, failed = err, new
                    break
                state, done = new, done + n
                self.keep(writer, state, jax.device_get(rec))
                if self.checkpoint_chunks and (k + 1) % self.checkpoint_chunks == 0 and done < self.n_steps:
                    checkpoint.write(self.out, state, self.params, self.frames, self.records,
                                     chunks_done=k + 1, steps_done=done, meta=self.meta)
                shown.update(done, float(state.t))
                if caught.signal is not None:
                    message = f"stopped by {caught.signal} at step {done} (t = {float(state.t):.6g} s)"
                    failure = errors.Stopped(message, caught.signal)
                    break
        shown.close()
        summary, by_name, failure = _summary(
            scene, state, self.records, self.frames, failure, failed, n_steps=done, compile_s=self.compile_s,
            run_s=time.perf_counter() - t0, recompiles=recompiles[0], provenance=self.meta["run"])
        if self.raised:
            summary["capacity_raised"] = self.raised
        if writer is not None:
            writer.summary(summary)
        result = Result(summary, state, self.frames.fluid, by_name, self.frames.solid, self.frames.crack)
        if failure is not None:
            failure.result = result
            raise failure
        return result


def _overflowed(state) -> bool:
    """A neighbour capacity overflowed in a chunk that did not blow up."""
    fluid = state.fluid
    return fluid is not None and int(fluid.neighbors.error) != 0 and not int(state.status.nonfinite)


def _with_capacities(scene: Scene, capacities: dict) -> Scene:
    """The scene with its neighbour search's capacities set to ``capacities``."""
    return scene.with_fluid_structure(spec=dataclasses.replace(scene.fluid.structure.spec, **capacities))


def _stopped(scene: Scene, failure, state, failed) -> dict:
    """``summary.json``'s ``"stopped"``: the cause ("guard", "capacity", "SIGINT",
    "SIGTERM"), the step and time it stopped at (a guard's: the first step it saw fail;
    ``failed``: the state it failed in) and the message."""
    if isinstance(failure, errors.Stopped):
        cause = failure.signal
    else:
        cause = "capacity" if isinstance(failure, errors.CapacityError) else "guard"
    step, t = int(state.step), float(state.t)
    if cause == "guard":
        step = int(failed.status.nonfinite_step)
    elif failed is not None and int(failed.status.overflow_step) >= 0:
        step = int(failed.status.overflow_step)
    if step != int(state.step):
        t = step * scene.dt
    return {"cause": cause, "step": step, "t_s": t, "message": str(failure)}


def _summary(scene, state, records, frames, failure, failed, **run):
    """``(summary, records by name, failure)`` of a run that ended or stopped (a
    ``"stopped"`` entry then): with no chunk done, the summary of its sizes; a crack
    capacity found too small here is the run's failure; a stopped run's metrics that
    cannot be computed are left out, said why under ``"unavailable"``."""
    summary, by_name = None, {}
    if records:
        record = jax.tree.map(lambda *r: np.concatenate(r), *records)
        try:
            summary, by_name = summary_mod.summary(scene, state, record, frames, **run)
        except errors.CapacityError as err:
            failure = failure or err
        except Exception as err:  # a stopped run's metrics: the summary must still be written
            if failure is None:
                raise
            summary = summary_mod.sizes(scene, state, **run)
            summary["unavailable"] = {"metrics": f"not computed for the stopped run ({err!r})"}
    if summary is None:
        summary = summary_mod.sizes(scene, state, **run)
    if failure is not None:
        summary["stopped"] = _stopped(scene, failure, state, failed)
        summary["finite"] = failed is None or not errors.nonfinite(int(failed.status.nonfinite))
    return summary, by_name, failure
