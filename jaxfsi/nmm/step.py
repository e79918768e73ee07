"""The solid's stepper: one Newmark step of an NMM body (or its one static solve), pure.

:func:`init` builds what depends on the parameters and stays fixed through a run (the
linear Newmark system, the scene's own loads); :func:`initial_state` the state at t = 0;
:func:`step` advances it, optionally under a coupled fluid's loads.
"""

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Scalar, ScalarLike

from . import cg, dynamics, elastic, fracturing, recycle
from . import contact as contact_mod
from .discretisation import ElementMatrices, PatchField
from .elastic import Material
from .scene import Solid


class SolidState(NamedTuple):
    """The body's motion (patch DOFs u, v, a and the recycled basis) and, where cracks
    grow, their :class:`fracturing.FractureState`."""

    motion: dynamics.Motion
    fracture: fracturing.FractureState | None = None


class Record(NamedTuple):
    """Per step: probe displacements (n_probes, 2) [m] and Cauchy stresses (n_probes, 3)
    [Pa] (xx, yy, xy; plane strain keeps zz aside), the energy [J/m] under the
    scene's own loads (None in a coupled step: the interface's record has the balance),
    the step's :class:`dynamics.StepInfo` and, where cracks grow, their
    :class:`fracturing.CrackRecord`."""

    probes: Float[Array, "n_probes 2"]
    stress: Float[Array, "n_probes 3"]
    energy: Float[Array, ""] | None
    info: dynamics.StepInfo
    crack: fracturing.CrackRecord | None = None


class Loads(NamedTuple):
    """The scene's own load vectors (n_patches, k) [N/m], built once a run
    (:func:`scene_loads`): gravity's, a unit horizontal acceleration of the supports'
    (None without a ground motion) and the point loads' at factor 1 (None without)."""

    gravity: PatchField
    ground: PatchField | None = None
    points: PatchField | None = None


class Constants(NamedTuple):
    """What a run builds once (:func:`init`): the Newmark system where it is the same every
    step (linear elasticity, no crack: None otherwise) and the scene's loads (None where
    cracks grow: they follow the cut cover)."""

    system: dynamics.System | None
    loads: Loads | None


def lumped_mass(solid: Solid, material: Material) -> PatchField | None:
    """The lumped mass (n_patches, k) [kg/m] where the model lumps it, else None."""
    S = solid.structure
    if S.model.mass.lumped:
        return elastic.lumped_mass(S.model, material, solid.quadrature, S.n_patches)
    return None


def scene_loads(solid: Solid, material: Material) -> Loads:
    """The scene's :class:`Loads` on its cover (quadrature sums: a run builds them once)."""
    S = solid.structure
    gravity = elastic.gravity_force(S.model, material, solid.quadrature, S.n_patches)
    ground = points = None
    if S.ground[0]:  # gravity's force is linear in g: a_g's part from a unit one
        unit = material.with_gravity([1.0, 0.0])
        ground = elastic.gravity_force(S.model, unit, solid.quadrature, S.n_patches)
    if solid.load_forces.shape[0]:
        points = elastic.nodal_force(S.model, solid.load_points, solid.load_forces.astype(gravity.dtype),
                                     S.n_patches)
    return Loads(gravity, ground, points)


def external_force(solid: Solid, material: Material, t: ScalarLike = 0.0,
                   loads: Loads | None = None) -> PatchField:
    """Gravity (less the supports' ground acceleration a_g(t)) plus the scene's point loads
    at time t [s] (ramped, ``load_ramp``), as generalised forces (n_patches, k);
    ``loads``: the scene's :func:`scene_loads` (None: built here)."""
    S = solid.structure
    loads = scene_loads(solid, material) if loads is None else loads
    f = loads.gravity
    if loads.ground is not None:
        f = f - S.ground_acceleration(t) * loads.ground
    if loads.points is not None:
        f = f + (S.load_factor(t) if S.load_ramp else 1.0) * loads.points
    return f


def carried_energy(solid: Solid, material: Material, motion: dynamics.Motion,
                   system: dynamics.System | None = None, added: ElementMatrices | None = None,
                   loads: Loads | None = None) -> Scalar:
    """T + Pi_int - f_ext . u [J/m] under the scene's own loads (``loads``: its
    :func:`scene_loads`, None: built here), plus 1/2 v M_a v of the fluid mass a coupled
    step carries with the solid (``added`` its element matrices, or None)."""
    f_ext = external_force(solid, material, loads=loads)
    e = dynamics.energy(solid.discretisation, material, motion, f_ext, lumped_mass(solid, material), system)
    if added is not None:
        e = e + 0.5 * jnp.sum(motion.v * elastic.apply_elements(added, solid.elements, motion.v))
    return e


def newmark_system(solid: Solid, material: Material, dt: ScalarLike,
                   added: ElementMatrices | None = None,
                   impedance: ElementMatrices | None = None) -> dynamics.System | None:
    """The Newmark system matrix when it is the same every step (linear elasticity), so a
    run builds it once; None for St. Venant-Kirchhoff (rebuilt every Newton iteration).
    ``added``, ``impedance``: the element matrices of an added mass and damping (:func:`step`)."""
    S = solid.structure
    if not S.model.kinematics.linear:
        return None
    c = 1.0 / (S.scheme.beta * dt * dt)
    inertia = dynamics.Inertia(c, S.scheme.gamma * dt * c, lumped_mass(solid, material), added, impedance)
    return dynamics.system(solid.discretisation, material, solid.u0, inertia, keep_parts=True,
                           dense_max_dofs=S.options.dense_max_dofs, invert=solid.fracture is None)


def init(solid: Solid, material: Material, dt: ScalarLike, added: ElementMatrices | None = None,
         impedance: ElementMatrices | None = None) -> Constants:
    """What a run builds once: its :class:`Constants` (a static scene: none; where cracks
    grow the state carries its own system)."""
    if solid.fracture is not None or solid.structure.scheme is None:
        return Constants(None, None)
    return Constants(newmark_system(solid, material, dt, added, impedance), scene_loads(solid, material))


def initial_state(solid: Solid, material: Material, dt: ScalarLike,
                  extra_force: PatchField | None = None,
                  added: ElementMatrices | None = None) -> SolidState:
    """Initial displacement and velocity; the acceleration from (M + M_a) a0 = f_ext -
    f_int(u0) - C v0, f_ext including ``extra_force`` (n_patches, k) (a coupled fluid's loads),
    M_a the element matrices ``added`` (the fluid's added mass, or None)."""
    S = solid.structure
    zero = jnp.zeros_like(solid.u0)
    if S.scheme is None:
        return SolidState(dynamics.Motion(solid.u0, zero, zero))
    lumped = lumped_mass(solid, material)
    f_ext = external_force(solid, material)
    if extra_force is not None:
        f_ext = f_ext + extra_force
    rhs = solid.free * (f_ext - elastic.internal_force(S.model, material, solid.quadrature, solid.u0))
    D = solid.discretisation
    _, _, c_times = dynamics.forces(D, material, lumped)
    if c_times is not None:
        rhs = rhs - solid.free * c_times(solid.v0)
    a0 = zero
    if lumped is not None and added is None:
        a0 = solid.free * rhs / lumped
    else:
        mass = dynamics.system(dataclasses.replace(D, aggregates=None), material, solid.u0,
                               dynamics.Inertia(1.0, lumped=lumped, added=added), stiffness_coef=0.0)
        matvec, precondition = dynamics.operator(mass, D)
        a0, _ = cg.solve(matvec, rhs, precondition, rtol=S.options.rtol, atol=S.options.atol,
                         max_iter=S.options.max_iter)
    basis = None
    if S.model.kinematics.linear and S.options.recycles(solid.u0.size):
        basis = recycle.empty(S.options.recycle, solid.u0)
    fs = None
    if solid.fracture is not None:
        system = newmark_system(solid, material, jnp.asarray(dt, solid.u0.dtype), added)
        fs = fracturing.initial_state(solid.fracture, solid.free, system)
    return SolidState(dynamics.Motion(solid.u0, solid.v0, a0, basis), fs)


def _record(solid: Solid, material, motion, f_ext, lumped, info, system=None, crack_record=None):
    model = solid.structure.model
    sigma = elastic.stress(model, material, solid.probes, motion.u)
    return Record(elastic.displacement(model, solid.probes, motion.u),
                  jnp.stack([sigma[:, 0, 0], sigma[:, 1, 1], sigma[:, 0, 1]], axis=1),
                  dynamics.energy(solid.discretisation, material, motion, f_ext, lumped, system), info,
                  crack_record)


def static(solid: Solid, material: Material) -> tuple[SolidState, Record]:
    """The static solution ``(state, record)``: f_int(u) = f_ext on the free DOFs."""
    S = solid.structure
    f_ext = external_force(solid, material)
    u, info = dynamics.static_solve(solid.discretisation, material, f_ext, solid.u0, S.options)
    zero = jnp.zeros_like(u)
    motion = dynamics.Motion(u, zero, zero)
    return SolidState(motion), _record(solid, material, motion, f_ext, None, info)


@jax.named_scope("nmm")
def step(solid: Solid, material: Material, constants: Constants, state: SolidState, t: ScalarLike,
         dt: ScalarLike, extra_force: PatchField | None = None,
         added: ElementMatrices | None = None,
         impedance: ElementMatrices | None = None) -> tuple[SolidState, Record]:
    """The solid at time t [s], a step dt [s] on (a static scene: its solve); returns
    ``(state, record)``. ``extra_force`` (n_patches, k): loads of this step on top of the
    scene's (a coupled fluid's, lagging a step: ``added`` and ``impedance`` the element
    matrices of its added mass and damping, :func:`dynamics.newmark_step`). Where cracks
    grow, a growth call follows the step (:func:`fracturing.grow`), and faces in contact
    push on each other (:mod:`.contact`), on the state's own system and cover."""
    S = solid.structure
    if S.scheme is None:
        return static(solid, material)
    fs = state.fracture
    current, faces, extra = solid, None, None
    system, loads = constants
    if fs is not None:
        current, system, loads = fracturing.view(solid, fs), fs.system, None
        faces = fracturing.faces(material, solid.fracture, fs)
    if faces is not None:
        extra = dynamics.ExtraForce(functools.partial(contact_mod.force, S.model, faces),
                                    functools.partial(contact_mod.tangent, S.model, faces),
                                    solid.fracture.contact.iterations)
    f_ext = external_force(current, material, t, loads)
    if extra_force is not None:
        f_ext = f_ext + extra_force
    lumped = lumped_mass(current, material)
    motion, info = dynamics.newmark_step(current.discretisation, S.scheme, material, f_ext, state.motion, dt,
                                         S.options, lumped, system, added, extra, impedance)
    crack_record = penetration = None
    if faces is not None:
        fs = fs._replace(faces=contact_mod.history(S.model, faces, motion.u))
        penetration = contact_mod.penetration(faces, fs.faces)
    if fs is not None:
        def rebuild(topo, free):
            return newmark_system(fracturing.view(solid, fs._replace(topology=topo, free=free)), material, dt,
                                  added)

        motion, fs, crack_record = fracturing.grow(S.model, material, solid.fracture, motion, fs, t, rebuild)
        crack_record = crack_record._replace(penetration=penetration)
    record = _record(current, material, motion, f_ext, lumped, info, system, crack_record)
    return SolidState(motion, fs), record
