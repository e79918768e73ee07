"""A solid-only scene (no fluid: no particles, no cell list traced) and its run.

:func:`make_solid_scene` builds the cover, quadrature, constraints, loads and probes on
the host and checks them; :func:`rollout` is the pure, differentiable run (nested
``lax.scan`` with ``jax.checkpoint``); :func:`simulate` is the host driver that the
package-level ``jaxfsi.simulate`` calls for a :class:`SolidScene`.
"""

import dataclasses
import functools
import math
import sys
import time
import warnings
from collections.abc import Callable
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import compiles
from .. import params as params_mod
from ..scan import checkpointed_scan
from . import cg, coarse, dynamics, elastic, fracturing, geometry, recycle, topology
from . import contact as contact_mod
from . import crack as crack_mod
from .cover import Cover


@dataclasses.dataclass(frozen=True)
class SolidStructure:
    """What is fixed at trace time (the jit key): model, time scheme (None: static),
    solver options, patch count, probe names, the rate [1/s] of the point loads' ramp (they
    scale by 1 + load_ramp t: an overload analysis; coupled, the fluid's gravity does too)
    and a horizontal harmonic ground acceleration a_g(t) = amplitude sin(2 pi frequency t)
    ([m/s^2], [Hz]) of the supports, the run being in their frame (a body force -rho a_g;
    coupled, on the fluid too: its tank moves with the supports)."""

    model: elastic.SolidModel
    scheme: dynamics.Newmark | None
    options: dynamics.SolverOptions
    n_patches: int
    probe_names: tuple[str, ...]
    load_ramp: float = 0.0
    ground: tuple[float, float] = (0.0, 0.0)

    def load_factor(self, t):
        """The point loads' factor 1 + load_ramp t at time t [s]."""
        return 1.0 + self.load_ramp * t

    def ground_acceleration(self, t):
        """The supports' horizontal acceleration a_g(t) = amplitude sin(2 pi frequency t)
        [m/s^2] at time t [s]."""
        amplitude, frequency = self.ground
        return amplitude * jnp.sin(2.0 * math.pi * frequency * t)


class SolidScene(eqx.Module):
    """A built solid scene: quadrature (simplex integration of every manifold element),
    ``free`` DOF mask (n_patches, k), point loads (``load_points``, ``load_forces`` (n, 2)
    [N/m]), ``probes`` (one point per name in ``structure.probe_names``), initial
    displacement/velocity (n_patches, k), ``params`` (:class:`elastic.Material`); with cracks
    that grow, their :class:`fracturing.Fracture` (None: none, and no fracture op traced)."""

    name: str = eqx.field(static=True)
    structure: SolidStructure = eqx.field(static=True)
    cover: Cover = eqx.field(static=True)
    quadrature: elastic.Points
    elements: jax.Array
    free: jax.Array
    load_points: elastic.Points
    load_forces: jax.Array
    probes: elastic.Points
    aggregates: coarse.Aggregates | None
    pattern: elastic.Pattern
    u0: jax.Array
    v0: jax.Array
    params: elastic.Material
    fracture: fracturing.Fracture | None
    dt: float = eqx.field(static=True)
    t_end: float = eqx.field(static=True)
    save_every: int = eqx.field(static=True)
    metrics: Callable | None = eqx.field(static=True)
    info: tuple[tuple[str, Any], ...] = eqx.field(static=True)

    n_fluid = 0
    n_wall = 0

    @property
    def n_patches(self) -> int:
        return self.structure.n_patches

    def get(self, key, default=None):
        return dict(self.info).get(key, default)


def edge_load(cover: Cover, a, b, traction):
    """Points and forces [N/m] of a distributed load along the segment a-b of the body:
    ``traction(s)`` (k,) -> (k, 2) [Pa] at arc-length fractions s in [0, 1]. The segment is
    split where it crosses mesh edges and each piece integrated by 2-point Gauss, so the
    work on the piecewise-linear weight functions is exact for a linear traction."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    r = b - a
    cuts = cover.mesh.crossings(a, b)
    g = 0.5 / math.sqrt(3.0)
    mid, half = 0.5 * (cuts[1:] + cuts[:-1]), 0.5 * (cuts[1:] - cuts[:-1])
    s = np.concatenate([mid - 2 * g * half, mid + 2 * g * half])
    ds = np.concatenate([half, half]) * np.linalg.norm(r)
    x = a + s[:, None] * r
    forces = np.asarray(traction(s), np.float64).reshape(-1, 2) * ds[:, None]
    return x, forces


def rigid_modes(cover: Cover, model: elastic.SolidModel):
    """The three rigid-body modes as DOF arrays (3, n_patches, k): x, y translation and
    rotation about the origin."""
    return np.moveaxis(elastic.rigid_modes(cover.mesh.nodes[cover.patch_node], model.dofs_per_patch), 2, 0)


def make_solid_scene(name, *, cover: Cover, model: elastic.SolidModel, material: elastic.Material,
                     fixed, loads=(), probes=(), scheme=None, options=None, dt=None, t_end=None,
                     u0=None, v0=None, save_every=None, metrics=None, info=None, spare_patches=0,
                     spare_elements=0, coarse_groups="auto", cracks=(), growth_rule=None, crack_capacity=64,
                     load_ramp=0.0, ground=(0.0, 0.0), contact=None) -> SolidScene:
    """Assemble a solid scene.

    Args:
      fixed: bool mask (n_patches, k) of constrained DOFs (held at their initial value).
      loads: pairs (points (n, 2) [m], forces (n, 2) [N/m]) of point loads.
      probes: pairs (name, point (2,) [m]) recorded every step.
      scheme: a :class:`dynamics.Newmark` for a dynamic run, None for one static solve.
      dt, t_end: the step and end time [s] of a dynamic run.
      spare_patches, spare_elements: unused capacity for patches and manifold elements that
        a crack will split off (masked: their DOFs fixed at zero, their quadrature
        weights zero), so that growing a crack never changes an array's shape.
      coarse_groups: aggregates of the two-level preconditioner ("auto": one per 8 patches,
        at most 1200 coarse DOFs, :func:`coarse.auto_groups`; 0: block Jacobi alone; none
        where cracks grow).
      cracks: polylines (k >= 2, 2) [m] that grow from their last vertex in the step by
        ``growth_rule`` (a :class:`fracturing.GrowthRule`; the material needs a strength),
        into the spare capacity, with room for ``crack_capacity`` segments.
      contact: a :class:`contact.ContactRule` for the crack faces (penalty and Coulomb
        friction, tan phi; None: they pass through each other).
      load_ramp: the point loads scale by 1 + load_ramp t [1/s] (0: constant).
      ground: (amplitude [m/s^2], frequency [Hz]) of a horizontal harmonic acceleration of
        the supports (the solid then moves in their frame).
    """
    if not (isinstance(spare_patches, int) and isinstance(spare_elements, int)
            and spare_patches >= 0 and spare_elements >= 0):
        raise ValueError(f"spare capacities must be non-negative integers, got {spare_patches}, "
                         f"{spare_elements}")
    k = model.dofs_per_patch
    fixed = np.asarray(fixed, bool)
    if fixed.shape != (cover.n_patches, k):
        raise ValueError(f"fixed must have shape {(cover.n_patches, k)}, got {fixed.shape}")
    if scheme is None or scheme.velocity_factor == 0:
        held = rigid_modes(cover, model)[:, fixed]
        if held.shape[1] < 3 or np.linalg.matrix_rank(held.T, tol=1e-9 * max(np.abs(held).max(), 1.0)) < 3:
            raise ValueError("the constraints leave the body free to move (a rigid-body mode is "
                             "unconstrained): fix more DOFs for a static solve")
    options = options or dynamics.SolverOptions()
    if not (math.isfinite(load_ramp) and load_ramp >= 0):
        raise ValueError(f"load_ramp must be a non-negative rate [1/s], got {load_ramp}")
    ground = tuple(float(g) for g in ground)
    if not (len(ground) == 2 and all(math.isfinite(g) for g in ground) and ground[1] >= 0):
        raise ValueError(f"ground must be (amplitude [m/s^2], frequency >= 0 [Hz]), got {ground}")
    fracture = None
    if contact is not None and not len(cracks):
        raise ValueError("contact is for crack faces: give the scene cracks")
    if len(cracks):
        if scheme is None:
            raise ValueError("cracks grow in a dynamic scene only: give it a time scheme")
        if growth_rule is None or material.t0 is None:
            raise ValueError("growing cracks need a growth_rule and a material with a strength (t0, "
                             "cohesion, phi)")
        if contact is not None and material.phi is None:
            raise ValueError("crack faces in contact need the material's friction angle phi")
        fracture = fracturing.prepare(cover, model, cracks, growth_rule, spare_elements=spare_elements,
                                      spare_patches=spare_patches, crack_capacity=crack_capacity,
                                      contact=contact)
        coarse_groups = 0
    if scheme is not None:
        if dt is None or not dt > 0 or t_end is None or not t_end > 0:
            raise ValueError(f"a dynamic scene needs positive dt and t_end, got {dt}, {t_end}")
    dt, t_end = (float(dt), float(t_end)) if scheme is not None else (0.0, 0.0)
    dtype = jnp.result_type(float)

    def stack(arrays):
        rows = [np.asarray(a, np.float64).reshape(-1, 2) for a in arrays]
        return np.concatenate(rows or [np.zeros((0, 2))])

    load_x, load_f = stack(p for p, _ in loads), stack(f for _, f in loads)
    names = tuple(n for n, _ in probes)
    probe_x = np.array([p for _, p in probes], np.float64).reshape(-1, 2)
    n_total = max(int(math.ceil(t_end / dt)), 1) if scheme is not None else 1
    structure = SolidStructure(model, scheme, options, cover.n_patches + spare_patches, names,
                               float(load_ramp), ground)

    # the patches the initial cracks split off start from their source's values
    source = np.arange(cover.n_patches + spare_patches) if fracture is None else np.asarray(fracture.source)

    def padded(values):
        values = np.zeros((cover.n_patches, k)) if values is None else np.asarray(values, np.float64)
        return jnp.asarray(np.concatenate([values, np.zeros((spare_patches, k))])[source], dtype)

    free = np.concatenate([~fixed, np.zeros((spare_patches, k), bool)])[source]
    if coarse_groups == "auto":
        coarse_groups = coarse.auto_groups(cover.n_patches, k)
    if not (isinstance(coarse_groups, int) and coarse_groups >= 0):
        raise ValueError(f"coarse_groups must be 'auto' or a non-negative integer, got {coarse_groups!r}")
    agg = coarse.aggregates(cover, k, coarse_groups, spare_patches) if coarse_groups else None
    load_points, probes = elastic.probe(cover, load_x), elastic.probe(cover, probe_x)
    if fracture is None:
        elements = np.concatenate([cover.element_patches, np.zeros((spare_elements, 3), int)])
        quadrature = elastic.spare_points(elastic.quadrature_points(cover, model), cover.n_elements,
                                          spare_elements, 4 * len(geometry.RULES[model.degree][1]))
        pattern = elastic.pattern(elements, cover.n_patches + spare_patches)
    else:  # the cracked topology's; no pattern (it changes as the cracks grow)
        elements, quadrature, pattern = fracture.topology.element_patches, fracture.topology.points, None
        relocate = jax.jit(topology.relocate)  # compiled: op by op it costs seconds
        load_points, probes = (relocate(fracture.topology, p) for p in (load_points, probes))
    return SolidScene(
        name=name, structure=structure, cover=cover, quadrature=quadrature,
        elements=jnp.asarray(elements, jnp.int32),
        free=jnp.asarray(free, dtype), load_points=load_points,
        load_forces=jnp.asarray(load_f, dtype), probes=probes,
        aggregates=agg, pattern=pattern, u0=padded(u0), v0=padded(v0),
        params=material, fracture=fracture, dt=dt, t_end=t_end,
        save_every=int(save_every or max(n_total // 40, 1)), metrics=metrics,
        info=tuple((info or {}).items()),
    )


def patches_on(cover: Cover, a, b, tol=1e-9):
    """Mask (n_patches,) of the physical patches whose node lies on the segment a-b [m]:
    on a mesh line, the only patches with weight there (to clamp or roll an edge)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    x = cover.mesh.nodes[cover.patch_node]
    d = b - a
    t = np.clip((x - a) @ d / (d @ d), 0.0, 1.0)
    scale = np.max(np.ptp(cover.mesh.nodes, axis=0))
    return np.linalg.norm(a + t[:, None] * d - x, axis=1) <= tol * scale


class Record(NamedTuple):
    """Per step: t [s], probe displacements (n_probes, 2) [m], energy [J/m], the step's
    :class:`dynamics.StepInfo` and, where cracks grow, their :class:`fracturing.CrackRecord`."""

    t: jax.Array
    probes: jax.Array
    energy: jax.Array
    info: dynamics.StepInfo
    crack: fracturing.CrackRecord | None = None


class State(NamedTuple):
    solid: dynamics.SolidState
    step: jax.Array
    t: jax.Array
    fracture: fracturing.FractureState | None = None


def _lumped(S: SolidStructure, scene, params):
    if S.model.mass == "lumped":
        return elastic.lumped_mass(S.model, params, scene.quadrature, S.n_patches)
    return None


class Loads(NamedTuple):
    """The scene's own load vectors (n_patches, k) [N/m], built once a run
    (:func:`scene_loads`): gravity's, a unit horizontal acceleration of the supports'
    (None without a ground motion) and the point loads' at factor 1 (None without)."""

    gravity: jax.Array
    ground: jax.Array | None = None
    points: jax.Array | None = None


def scene_loads(scene: SolidScene, params) -> Loads:
    """The scene's :class:`Loads` on its cover (quadrature sums: a run builds them once)."""
    S = scene.structure
    gravity = elastic.gravity_force(S.model, params, scene.quadrature, S.n_patches)
    ground = points = None
    if S.ground[0]:  # gravity's force is linear in g: a_g's part from a unit one
        unit = eqx.tree_at(lambda m: m.gravity, params, jnp.asarray([1.0, 0.0], gravity.dtype))
        ground = elastic.gravity_force(S.model, unit, scene.quadrature, S.n_patches)
    if scene.load_forces.shape[0]:
        points = elastic.nodal_force(S.model, scene.load_points, scene.load_forces.astype(gravity.dtype),
                                     S.n_patches)
    return Loads(gravity, ground, points)


def external_force(scene: SolidScene, params, t=0.0, loads: Loads | None = None):
    """Gravity (less the supports' ground acceleration a_g(t)) plus the scene's point loads
    at time t [s] (ramped, ``load_ramp``), as generalised forces (n_patches, k);
    ``loads``: the scene's :func:`scene_loads` (None: built here)."""
    S = scene.structure
    loads = scene_loads(scene, params) if loads is None else loads
    f = loads.gravity
    if loads.ground is not None:
        f = f - S.ground_acceleration(t) * loads.ground
    if loads.points is not None:
        f = f + (S.load_factor(t) if S.load_ramp else 1.0) * loads.points
    return f


def carried_energy(scene: SolidScene, params, solid: dynamics.SolidState, prebuilt=None, added=None,
                   loads: Loads | None = None):
    """T + Pi_int - f_ext . u [J/m] under the scene's own loads (``loads``: its
    :func:`scene_loads`, None: built here), plus 1/2 v M_a v of the fluid mass a coupled
    step carries with the solid (``added`` its element matrices, or None)."""
    S = scene.structure
    e = dynamics.energy(S.model, params, scene.quadrature, solid, external_force(scene, params, loads=loads),
                        _lumped(S, scene, params), scene.elements, prebuilt)
    if added is not None:
        e = e + 0.5 * jnp.sum(solid.v * elastic.apply_elements(added, scene.elements, solid.v))
    return e


def _record(scene, params, state, f_ext, lumped, info, prebuilt=None, crack_record=None):
    S = scene.structure
    return Record(state.t, elastic.displacement(S.model, scene.probes, state.solid.u),
                  dynamics.energy(S.model, params, scene.quadrature, state.solid, f_ext, lumped,
                                  scene.elements, prebuilt), info, crack_record)


def initial_state(scene: SolidScene, params, extra_force=None, added=None) -> State:
    """Initial displacement and velocity; the acceleration from (M + M_a) a0 = f_ext -
    f_int(u0) - C v0, f_ext including ``extra_force`` (n_patches, k) (a coupled fluid's loads),
    M_a the element matrices ``added`` (the fluid's added mass, or None)."""
    S = scene.structure
    zero = jnp.zeros_like(scene.u0)
    if S.scheme is None:
        return State(dynamics.SolidState(scene.u0, zero, zero), jnp.int32(0), jnp.zeros((), scene.u0.dtype))
    lumped = _lumped(S, scene, params)
    f_ext = external_force(scene, params)
    if extra_force is not None:
        f_ext = f_ext + extra_force
    rhs = scene.free * (f_ext - elastic.internal_force(S.model, params, scene.quadrature, scene.u0))
    _, _, c_times = dynamics.forces(S.model, params, scene.quadrature, scene.elements, lumped)
    if c_times is not None:
        rhs = rhs - scene.free * c_times(scene.v0)
    a0 = zero
    if lumped is not None and added is None:
        a0 = scene.free * rhs / lumped
    else:
        mass = dynamics.system(S.model, params, scene.quadrature, scene.elements, scene.free, scene.u0,
                               1.0, lumped, stiffness_coef=0.0, added=added, pattern=scene.pattern)
        matvec, precondition = dynamics.operator(mass, scene.elements, scene.free)
        a0, _ = cg.solve(matvec, rhs, precondition, rtol=S.options.rtol, atol=S.options.atol,
                         max_iter=S.options.max_iter)
    basis = None
    if S.model.kinematics == "linear" and S.options.recycles(scene.u0.size):
        basis = recycle.empty(S.options.recycle, scene.u0)
    fs = None
    if scene.fracture is not None:
        system = prebuilt_system(scene, params, jnp.asarray(scene.dt, scene.u0.dtype), added)
        fs = fracturing.initial_state(scene.fracture, scene.free, system)
    return State(dynamics.SolidState(scene.u0, scene.v0, a0, basis), jnp.int32(0),
                 jnp.zeros((), scene.u0.dtype), fs)


def prebuilt_system(scene: SolidScene, params, dt, added=None, impedance=None):
    """The Newmark system matrix when it is the same every step (linear elasticity), so a
    run builds it once; None for St. Venant-Kirchhoff (rebuilt every Newton iteration).
    ``added``, ``impedance``: the element matrices of an added mass and damping (:func:`step`)."""
    S = scene.structure
    if S.model.kinematics != "linear":
        return None
    c = 1.0 / (S.scheme.beta * dt * dt)
    return dynamics.system(S.model, params, scene.quadrature, scene.elements, scene.free, scene.u0, c,
                           _lumped(S, scene, params), scene.aggregates, keep_parts=True, added=added,
                           dense_max_dofs=S.options.dense_max_dofs, pattern=scene.pattern,
                           damping_coef=S.scheme.gamma * dt * c, invert=scene.fracture is None,
                           impedance=impedance)


@jax.named_scope("nmm")
def step(scene: SolidScene, params, state: State, dt, prebuilt=None, extra_force=None, added=None,
         impedance=None, loads: Loads | None = None):
    """One Newmark step of the solid; returns ``(state, record)``. ``prebuilt``: from
    :func:`prebuilt_system` for this dt and ``added`` (optional; where cracks grow, the
    state's own); ``extra_force`` (n_patches, k): loads of this step on top of the scene's
    (a coupled fluid's, lagging a step: ``added`` and ``impedance`` the element matrices of
    its added mass and damping, :func:`dynamics.newmark_step`). Where cracks grow, a growth
    call follows the step (:func:`fracturing.grow`), and faces in contact push on each
    other (:mod:`.contact`). ``loads``: the scene's :func:`scene_loads`, built once a run
    (None, or a cracking solid: built here on its current cover)."""
    S = scene.structure
    fs = state.fracture
    current, faces, extra = scene, None, None
    if fs is not None:
        current, prebuilt, loads = fracturing.view(scene, fs), fs.system, None
        faces = fracturing.faces(params, scene.fracture, fs)
    if faces is not None:
        extra = dynamics.ExtraForce(functools.partial(contact_mod.force, S.model, faces),
                                    functools.partial(contact_mod.tangent, S.model, faces),
                                    scene.fracture.contact.iterations)
    t = state.t + dt
    f_ext = external_force(current, params, t, loads)
    if extra_force is not None:
        f_ext = f_ext + extra_force
    lumped = _lumped(S, current, params)
    solid, info = dynamics.newmark_step(S.model, S.scheme, params, current.quadrature, current.elements,
                                        current.free, f_ext, state.solid, dt, S.options, lumped, prebuilt,
                                        current.aggregates, added, current.pattern, extra, impedance)
    crack_record = penetration = None
    if faces is not None:
        fs = fs._replace(faces=contact_mod.history(S.model, faces, solid.u))
        penetration = contact_mod.penetration(faces, fs.faces)
    if fs is not None:
        def rebuild(topo, free):
            return prebuilt_system(fracturing.view(scene, fs._replace(topology=topo, free=free)), params, dt,
                                   added)

        solid, fs, crack_record = fracturing.grow(S.model, params, scene.fracture, solid, fs, t, rebuild)
        crack_record = crack_record._replace(penetration=penetration)
    new = State(solid, state.step + 1, t, fs)
    return new, _record(current, params, new, f_ext, lumped, info, prebuilt, crack_record)


def static(scene: SolidScene, params):
    """The static solution ``(state, record)``: f_int(u) = f_ext on the free DOFs."""
    S = scene.structure
    f_ext = external_force(scene, params)
    u, info = dynamics.static_solve(S.model, params, scene.quadrature, scene.elements, scene.free,
                                    f_ext, scene.u0, S.options, scene.aggregates, scene.pattern)
    zero = jnp.zeros_like(u)
    state = State(dynamics.SolidState(u, zero, zero), jnp.int32(1), jnp.zeros((), u.dtype))
    return state, _record(scene, params, state, f_ext, None, info)


def rollout(scene: SolidScene, params, n_steps: int, state: State | None = None, *, chunk=None,
            record_every: int = 1, checkpoint: bool = True):
    """Pure, differentiable run of ``n_steps`` Newmark steps (a static scene: its one solve,
    ``n_steps`` ignored): ``(final_state, records)``, every ``record_every``-th step's
    :class:`Record` stacked on axis 0; reverse mode keeps one state per checkpointed
    ``chunk`` (:func:`jaxfsi.scan.checkpointed_scan`). ``params``: a :class:`Material`
    matching the scene's (None: its own), validated."""
    params = params_mod.checked(scene.params, params)
    if scene.structure.scheme is None:
        state, record = static(scene, params)
        return state, jax.tree.map(lambda r: r[None], record)
    state = initial_state(scene, params) if state is None else state
    dt = jnp.asarray(scene.dt, scene.u0.dtype)
    prebuilt, loads = _run_constants(scene, params)
    return checkpointed_scan(lambda s: step(scene, params, s, dt, prebuilt, loads=loads), state, n_steps,
                             chunk=chunk, record_every=record_every, checkpoint=checkpoint)


def _run_constants(scene: SolidScene, params):
    """What a run builds once, ``(prebuilt system, scene loads)``: both None where cracks
    grow (the state carries its system; the loads follow the cut cover)."""
    if scene.fracture is not None:
        return None, None
    return prebuilt_system(scene, params, jnp.asarray(scene.dt, scene.u0.dtype)), scene_loads(scene, params)


@functools.lru_cache(maxsize=16)
def _compiled(S: SolidStructure, n: int):
    """A chunk of n steps; the (linear) system and the loads come in built, once a run."""
    def run(scene, params, state, constants):
        dt = jnp.asarray(scene.dt, scene.u0.dtype)
        prebuilt, loads = constants
        return jax.lax.scan(lambda s, _: step(scene, params, s, dt, prebuilt, loads=loads), state, None,
                            length=n)

    return jax.jit(run)


def _check(scene, records, first_step):
    from ..simulate import SimulationError

    bad = ~np.isfinite(np.asarray(records.probes)).all(axis=(1, 2)) | ~np.isfinite(np.asarray(records.energy))
    if bad.any():
        k = int(np.argmax(bad))
        raise SimulationError(f"non-finite displacement of the solid at step {first_step + k + 1} "
                              f"in scene {scene.name!r}")


def cg_report(converged, residual, iterations):
    """``(all converged, metrics)`` of a run's per-step CG records (host arrays); a missed
    tolerance is a warning naming the first step that missed it."""
    ok = bool(np.all(converged))
    if not ok:
        k = int(np.argmin(converged))
        warnings.warn(f"a CG solve missed its tolerance at step {k + 1} (relative residual "
                      f"{float(residual[k]):.3g} after {int(iterations[k])} iterations)", stacklevel=3)
    return ok, {"cg_iterations_max": int(np.max(iterations)), "cg_residual_max": float(np.max(residual))}


def simulate(scene: SolidScene, *, t_end=None, n_steps=None, params=None, progress=None):
    """Run a solid scene: one static solve, or Newmark steps to ``t_end`` in compiled
    chunks of ``save_every`` steps. A CG solve that missed its tolerance gives a warning
    and ``cg_converged: false`` in the summary."""
    from ..simulate import Result

    S = scene.structure
    params = params_mod.checked(scene.params, params)
    t0 = time.perf_counter()
    if S.scheme is None:
        fn = jax.jit(static)
        compiled = fn.lower(scene, params).compile()
        compile_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        state, rec = compiled(scene, params)
        rec = jax.tree.map(lambda r: np.asarray(r)[None], rec)
        run_s = time.perf_counter() - t0
        _check(scene, rec, 0)
        frames = [(0.0, np.asarray(state.solid.u))]
        n_steps = 1
    else:
        if n_steps is None:
            t_end = scene.t_end if t_end is None else t_end
            if not t_end > 0:
                raise ValueError(f"t_end must be positive, got {t_end}")
            n_steps = int(math.ceil(t_end / scene.dt - 1e-9))
        chunk = min(scene.save_every, n_steps)
        n_chunks = int(math.ceil(n_steps / chunk))
        n_steps = n_chunks * chunk
        state = jax.jit(initial_state)(scene, params)
        constants = jax.jit(_run_constants)(scene, params)
        compiled = _compiled(S, chunk).lower(scene, params, state, constants).compile()
        compile_s = time.perf_counter() - t0
        frames = [(0.0, np.asarray(state.solid.u))]
        crack_frames = [crack_frame(state)] if scene.fracture is not None else []
        chunks = []
        t0 = time.perf_counter()
        progress = sys.stderr.isatty() if progress is None else progress
        with compiles.counting() as recompiles:
            for c in range(n_chunks):
                state, rec = compiled(scene, params, state, constants)
                rec = jax.device_get(rec)
                _check(scene, rec, c * chunk)
                chunks.append(rec)
                frames.append((float(state.t), np.asarray(state.solid.u)))
                if scene.fracture is not None:
                    crack_frames.append(crack_frame(state))
                if progress:
                    sys.stderr.write(f"\rstep {(c + 1) * chunk}/{n_steps}  t = {float(state.t):.4g} s")
        if progress:
            sys.stderr.write("\n")
        run_s = time.perf_counter() - t0
        rec = jax.tree.map(lambda *r: np.concatenate(r), *chunks)
    info = rec.info
    converged, cg_metrics = cg_report(info.converged, info.cg_residual, info.cg_iterations)
    records = {"t": np.asarray(rec.t), "energy": np.asarray(rec.energy),
               "newton_residual": np.asarray(info.newton_residual)}
    for j, name in enumerate(S.probe_names):
        records[name] = np.asarray(rec.probes[:, j])
    summary = {
        "scene": scene.name,
        "precision": "float64" if scene.u0.dtype == jnp.float64 else "float32",
        "n_fluid": 0, "n_virtual": 0,
        "n_patches": scene.cover.n_patches, "n_elements": scene.cover.n_elements,
        "n_dof": scene.cover.n_patches * S.model.dofs_per_patch,
        "capacity": {"patches": S.n_patches, "elements": int(scene.elements.shape[0])},
        "cover_order": S.model.order,
        "n_steps": n_steps, "dt_s": scene.dt, "t_end_s": float(state.t),
        "compile_s": compile_s, "run_s": run_s, "particle_steps_per_s": 0.0,
        "finite": True,
        "cg_converged": converged,
        "metrics": cg_metrics,
        "series": {},
    }
    if state.fracture is not None:
        crack_summary(scene, rec.crack, state, summary, records, recompiles[0])
    if scene.metrics is not None:
        metrics, series = scene.metrics(scene, records, state, frames)
        summary["metrics"].update(metrics)
        summary["series"].update(series)
    return Result(summary, state, frames, records, crack_frames=crack_frames if S.scheme else [])


def crack_frame(state: State):
    """``(t, u, topology, cracks)`` on the host: a snapshot of a cracking run."""
    fs = jax.device_get(state.fracture)
    return float(state.t), np.asarray(state.solid.u), fs.topology, fs.cracks


def crack_summary(scene, rec: fracturing.CrackRecord, state: State, summary, records, recompiles):
    """A cracking run's records, metrics and series (``summary.json``'s crack keys, issue 6),
    after the capacities are checked (a :class:`CapacityError` naming the one that overflowed)."""
    fs = jax.device_get(state.fracture)
    crack_mod.check(fs.cracks)
    topology.check(fs.topology, scene.elements.shape[0] - scene.cover.n_elements,
                   scene.structure.n_patches - scene.cover.n_patches)
    records.update({"crack_length": np.asarray(rec.length), "crack_opening": np.asarray(rec.opening),
                    "tension_fraction": np.asarray(rec.tension_fraction),
                    "growth_events": np.asarray(rec.events)})
    if rec.penetration is not None:
        records["crack_penetration"] = np.asarray(rec.penetration)
        summary["metrics"]["crack_penetration_max_m"] = float(np.max(rec.penetration))
    first = float(fs.first_growth)
    S = scene.structure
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
