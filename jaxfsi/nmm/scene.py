"""The solid part of a scene: an NMM body on its cover, built and checked on the host.

:func:`solid` builds the part from a cover, a model, constraints, loads and probes (and
the cracks that may grow in it): the quadrature of every manifold element (simplex
integration), the free-DOF mask, the point loads, the probes and the spare capacity a
crack splits patches into. What is fixed at trace time is its :class:`SolidStructure`.
"""

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import coarse, dynamics, elastic, fracturing, geometry, topology
from .cover import Cover
from .discretisation import Discretisation
from .model import SolidModel


@dataclasses.dataclass(frozen=True)
class SolidStructure:
    """What is fixed at trace time (the jit key): model, time scheme (None: static),
    solver options, patch count, probe names, the rate [1/s] of the point loads' ramp (they
    scale by 1 + load_ramp t: an overload analysis; coupled, the fluid's gravity does too)
    and a horizontal harmonic ground acceleration a_g(t) = amplitude sin(2 pi frequency t)
    ([m/s^2], [Hz]) of the supports, the run being in their frame (a body force -rho a_g;
    coupled, on the fluid too: its tank moves with the supports)."""

    model: SolidModel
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

class Solid(eqx.Module):
    """A built solid: quadrature (simplex integration of every manifold element),
    ``free`` DOF mask (n_patches, k), point loads (``load_points``, ``load_forces`` (n, 2)
    [N/m]), ``probes`` (one point per name in ``structure.probe_names``), initial
    displacement/velocity (n_patches, k); with cracks that grow, their
    :class:`fracturing.Fracture` (None: none, and no fracture op traced)."""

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
    fracture: fracturing.Fracture | None

    @property
    def n_patches(self) -> int:
        return self.structure.n_patches

    @property
    def discretisation(self) -> Discretisation:
        """The body as the solvers see it (:class:`~.discretisation.Discretisation`)."""
        return Discretisation(self.structure.model, self.quadrature, self.elements, self.free,
                              self.aggregates, self.pattern)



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


def rigid_modes(cover: Cover, model: SolidModel):
    """The three rigid-body modes as DOF arrays (3, n_patches, k): x, y translation and
    rotation about the origin."""
    return np.moveaxis(elastic.rigid_modes(cover.mesh.nodes[cover.patch_node], model.dofs_per_patch), 2, 0)


def solid(*, cover: Cover, model: SolidModel, material: elastic.Material, fixed, loads=(), probes=(),
          scheme=None, options=None, u0=None, v0=None, spare_patches=0, spare_elements=0,
          coarse_groups="auto", cracks=(), growth_rule=None, crack_capacity=64, load_ramp=0.0,
          ground=(0.0, 0.0), contact=None) -> Solid:
    """Assemble a solid part (the scene's timing: :func:`jaxfsi.make_solid_scene`).

    Args:
      fixed: bool mask (n_patches, k) of constrained DOFs (held at their initial value).
      loads: pairs (points (n, 2) [m], forces (n, 2) [N/m]) of point loads.
      probes: pairs (name, point (2,) [m]) recorded every step.
      scheme: a :class:`dynamics.Newmark` for a dynamic run, None for one static solve.
      material: the default material (checked: a crack needs its strength).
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
    k = model.dofs_per_patch
    fixed = np.asarray(fixed, bool)
    _check(cover, model, fixed, scheme, spare_patches, spare_elements, load_ramp, ground)
    options = options or dynamics.SolverOptions()
    ground = tuple(float(g) for g in ground)
    fracture = _fracture(cover, model, material, scheme, cracks, growth_rule, contact,
                         spare_elements=spare_elements, spare_patches=spare_patches,
                         crack_capacity=crack_capacity)
    if fracture is not None:
        coarse_groups = 0
    dtype = jnp.result_type(float)

    def stack(arrays):
        rows = [np.asarray(a, np.float64).reshape(-1, 2) for a in arrays]
        return np.concatenate(rows or [np.zeros((0, 2))])

    load_x, load_f = stack(p for p, _ in loads), stack(f for _, f in loads)
    names = tuple(n for n, _ in probes)
    probe_x = np.array([p for _, p in probes], np.float64).reshape(-1, 2)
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
    return Solid(
        structure=structure, cover=cover, quadrature=quadrature, elements=jnp.asarray(elements, jnp.int32),
        free=jnp.asarray(free, dtype), load_points=load_points, load_forces=jnp.asarray(load_f, dtype),
        probes=probes, aggregates=agg, pattern=pattern, u0=padded(u0), v0=padded(v0), fracture=fracture,
    )

def _check(cover: Cover, model, fixed, scheme, spare_patches, spare_elements, load_ramp, ground):
    """Refuse what a solid part cannot be built from, naming it."""
    if not (isinstance(spare_patches, int) and isinstance(spare_elements, int)
            and spare_patches >= 0 and spare_elements >= 0):
        raise ValueError(f"spare capacities must be non-negative integers, got {spare_patches}, "
                         f"{spare_elements}")
    k = model.dofs_per_patch
    if fixed.shape != (cover.n_patches, k):
        raise ValueError(f"fixed must have shape {(cover.n_patches, k)}, got {fixed.shape}")
    if scheme is None or scheme.velocity_factor == 0:
        held = rigid_modes(cover, model)[:, fixed]
        if held.shape[1] < 3 or np.linalg.matrix_rank(held.T, tol=1e-9 * max(np.abs(held).max(), 1.0)) < 3:
            raise ValueError("the constraints leave the body free to move (a rigid-body mode is "
                             "unconstrained): fix more DOFs for a static solve")
    if not (math.isfinite(load_ramp) and load_ramp >= 0):
        raise ValueError(f"load_ramp must be a non-negative rate [1/s], got {load_ramp}")
    ground = tuple(float(g) for g in ground)
    if not (len(ground) == 2 and all(math.isfinite(g) for g in ground) and ground[1] >= 0):
        raise ValueError(f"ground must be (amplitude [m/s^2], frequency >= 0 [Hz]), got {ground}")


def _fracture(cover: Cover, model, material, scheme, cracks, growth_rule, contact, **capacities):
    """The cracks' :class:`fracturing.Fracture` (None without cracks), checked."""
    if contact is not None and not len(cracks):
        raise ValueError("contact is for crack faces: give the scene cracks")
    if not len(cracks):
        return None
    if scheme is None:
        raise ValueError("cracks grow in a dynamic scene only: give it a time scheme")
    if growth_rule is None or material.t0 is None:
        raise ValueError("growing cracks need a growth_rule and a material with a strength (t0, "
                         "cohesion, phi)")
    if contact is not None and material.phi is None:
        raise ValueError("crack faces in contact need the material's friction angle phi")
    return fracturing.prepare(cover, model, cracks, growth_rule, contact=contact, **capacities)


def patches_on(cover: Cover, a, b, tol=1e-9):
    """Mask (n_patches,) of the physical patches whose node lies on the segment a-b [m]:
    on a mesh line, the only patches with weight there (to clamp or roll an edge)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    x = cover.mesh.nodes[cover.patch_node]
    d = b - a
    t = np.clip((x - a) @ d / (d @ d), 0.0, 1.0)
    scale = np.max(np.ptp(cover.mesh.nodes, axis=0))
    return np.linalg.norm(a + t[:, None] * d - x, axis=1) <= tol * scale

