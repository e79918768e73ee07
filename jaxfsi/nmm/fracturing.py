"""A solid whose cracks grow inside the compiled step.

The scene's part is a :class:`Fracture`: the cover's :class:`~.topology.Topology` with the
scene's initial cracks already cut into it (:func:`prepare`, on the host), the
:class:`~.crack.Cracks`, a pair of points either side of each crack's mouth (its
opening) and the :class:`GrowthRule`. The run's part is a :class:`FractureState` in the
scan carry: the topology, the cracks, the free-DOF mask and the linear Newmark system of
the current topology. After each Newmark step :func:`grow` lets every tip grow across one
element at most (:func:`.crack.grow`), carries the patch arrays over to the patches split
off (the field continuous at the moment of splitting) and, only where a tip grew, rebuilds
the system (``lax.cond``), so the step compiles once whatever the cracks do. A tip moves
one element a step: the crack speed is bounded by the element size over dt.
"""

import dataclasses
import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import contact as contact_mod
from . import crack, elastic, recycle, topology
from .cover import Cover
from .model import SolidModel


@dataclasses.dataclass(frozen=True)
class GrowthRule:
    """How tips grow (:func:`.crack.grow`): the stress checked against the criterion is
    the mean within ``radius`` [m] ahead of the tip, the direction that of the mean within
    ``direction_radius`` [m]; ``tol`` [m] steps a tip off the edge it sits on."""

    radius: float
    direction_radius: float
    tol: float

    def __post_init__(self):
        for name in ("radius", "direction_radius", "tol"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"the growth rule's {name} must be a positive length [m], got {value!r}")


class Fracture(eqx.Module):
    """The cracked topology at t = 0 and ``source`` (P,), the patch of the uncut cover each
    of its patches started from (map the cover's per-patch arrays with it), the cracks, the
    ``mouths`` (2 n_cracks points: each crack's pair either side of the middle of its first
    segment inside the body) with their unit ``normals`` (n_cracks, 2), the ``rule`` and
    the faces' :class:`~.contact.ContactRule` (None: faces that pass through each other)."""

    topology: topology.Topology
    source: jax.Array
    cracks: crack.Cracks
    mouths: elastic.Points
    normals: jax.Array
    rule: GrowthRule = eqx.field(static=True)
    contact: contact_mod.ContactRule | None = eqx.field(static=True, default=None)


class FractureState(NamedTuple):
    """In the scan carry: ``topology``, ``cracks``, ``free`` (P, k) DOF mask, ``system`` the
    prebuilt Newmark system of the topology (None: rebuilt every Newton iteration),
    ``first_growth`` the time [s] of the first growth event (-1 before it) and, with
    contact, the faces' :class:`~.contact.History`."""

    topology: topology.Topology
    cracks: crack.Cracks
    free: jax.Array
    system: object
    first_growth: jax.Array
    faces: contact_mod.History | None = None


class CrackRecord(NamedTuple):
    """Per step: total crack ``length`` [m], the share of the grown length made in tension,
    each crack's ``opening`` (n_cracks,) [m] (the normal jump across its mouth), the
    ``tip`` (n_cracks, 2) [m], the step's growth ``events`` and, with contact, the deepest
    ``penetration`` of closed faces [m]."""

    length: jax.Array
    tension_fraction: jax.Array
    opening: jax.Array
    tip: jax.Array
    events: jax.Array
    penetration: jax.Array | None = None


def _snap(cover: Cover, line, scale):
    """The polyline with its tip moved forward along its last segment to the far edge of
    the triangle it ends in (tips lie on manifold-element boundaries, paper section 5.3)."""
    a, b = line[-2], line[-1]
    d = (b - a) / np.linalg.norm(b - a)
    nodes, tri = jnp.asarray(cover.mesh.nodes), jnp.asarray(cover.mesh.triangles)
    ahead = jax.jit(crack.exit_point)(nodes, tri, jnp.asarray(b - 1e-6 * scale * d), jnp.asarray(d),
                                         1e-9 * scale)  # compiled: op by op it costs seconds
    if bool(ahead.found):
        line = line.copy()
        line[-1] = np.asarray(ahead.point)
    return line


def prepare(cover: Cover, model: SolidModel, polylines, rule: GrowthRule, *, spare_elements: int,
            spare_patches: int, crack_capacity: int,
            contact: contact_mod.ContactRule | None = None) -> Fracture:
    """The :class:`Fracture` of ``cover`` with the cracks ``polylines`` ((k >= 2, 2) [m], each
    growing from its last vertex, which is moved to the far edge of its triangle) cut into
    it, with room for ``spare_elements`` pieces, ``spare_patches`` patches and
    ``crack_capacity`` segments, the faces in ``contact`` by that rule (or None). Refused:
    a crack outside the body, one through an element the body's boundary clips (or
    through one element twice), a capacity that overflows."""
    scale = float(np.max(np.ptp(cover.mesh.nodes, axis=0)))
    lines = [_snap(cover, np.asarray(p, np.float64), scale) for p in polylines]
    cracks = crack.from_polylines(lines, crack_capacity)
    topo = topology.from_cover(cover, model.degree, spare_elements, spare_patches)
    cut = jax.jit(topology.apply_cut)
    source = jnp.arange(topo.patch_node.shape[0], dtype=jnp.int32)
    mouths, normals = [], []
    for k, line in enumerate(lines):
        inside_any = False
        for a, b in zip(line[:-1], line[1:]):
            fractions = cover.mesh.crossings(a, b)
            middles = a + 0.5 * (fractions[1:] + fractions[:-1])[:, None] * (b - a)
            inside = cover.contains(middles)
            if not inside.any():
                continue
            if not inside_any:
                normal = np.array([a[1] - b[1], b[0] - a[0]]) / np.linalg.norm(b - a)
                j = int(np.argmax(inside))
                first = middles[j]
                offset = 1e-3 * (fractions[j + 1] - fractions[j]) * np.linalg.norm(b - a)
                mouths += [first + offset * normal, first - offset * normal]
                normals.append(normal)
            inside_any = True
            for e in np.unique(cover.locate(middles[inside])):
                topo, step = cut(topo, jnp.int32(e), jnp.asarray(a), jnp.asarray(b))
                source = source[step]
                if bool(topo.unsupported):
                    raise ValueError(f"crack {k} crosses manifold element {int(e)} where the body's boundary "
                                     f"clips it or twice: give it vertices on element edges, away from "
                                     f"the boundary")
        if not inside_any:
            raise ValueError(f"crack {k} lies outside the body")
    topology.check(topo, spare_elements, spare_patches)
    return Fracture(topo, source, cracks, elastic.probe(cover, np.array(mouths)),
                    jnp.asarray(np.array(normals), jnp.result_type(float)), rule, contact)


def initial_state(fr: Fracture, free, system) -> FractureState:
    """The run's fracture state at t = 0 on the scene's ``free`` mask, ``system`` its
    Newmark system."""
    history = None
    if fr.contact is not None:
        history = contact_mod.initial_history(fr.topology, fr.contact, free.dtype)
    return FractureState(fr.topology, fr.cracks, free, system, -jnp.ones((), free.dtype), history)


def faces(material, fr: Fracture, fs: FractureState) -> contact_mod.Faces | None:
    """The crack faces' contact points in the current topology (None: no contact)."""
    if fr.contact is None:
        return None
    return contact_mod.faces(material, fs.topology, fr.contact, fs.faces)


def view(scene, fs: FractureState):
    """The scene as its current topology has it: the quadrature, elements and free DOFs of
    ``fs``, the loads and probes moved into the pieces cut so far."""
    topo = fs.topology
    moved = (topology.relocate(topo, scene.load_points), topology.relocate(topo, scene.probes))
    return eqx.tree_at(lambda s: (s.quadrature, s.elements, s.free, s.load_points, s.probes), scene,
                       (topo.points, topo.element_patches, fs.free) + moved)


def opening(model, fr: Fracture, topo: topology.Topology, u):
    """Each crack's opening (n_cracks,) [m]: the jump of the normal displacement across its
    mouth (positive: open)."""
    jump = elastic.displacement(model, topology.relocate(topo, fr.mouths), u).reshape(-1, 2, 2)
    return jnp.sum((jump[:, 0] - jump[:, 1]) * fr.normals, axis=1)


@jax.named_scope("fracture")
def grow(model, material, fr: Fracture, solid, fs: FractureState, t, rebuild):
    """One growth call after a step (:func:`.crack.grow`): the solid state (u, v, a) and
    the free mask carried over to the split patches; the system rebuilt, ``rebuild(topology,
    free)``, where a tip grew (and the recycled basis emptied). Returns ``(solid, fs,
    CrackRecord)``."""
    rule = fr.rule
    topo, cracks, u, source, grew = crack.grow(model, material, fs.topology, fs.cracks, solid.u, rule.tol,
                                                rule.radius, rule.direction_radius)
    events = jnp.sum(grew.astype(jnp.int32))
    free = fs.free[source]
    system = fs.system
    if system is not None:
        system = jax.lax.cond(events > 0, lambda: rebuild(topo, free), lambda: system)
    basis = solid.basis
    if basis is not None:
        empty = recycle.empty(basis.X.shape[0], u)
        basis = jax.tree.map(lambda e, b: jnp.where(events > 0, e, b), empty, basis)
    solid = solid._replace(u=u, v=solid.v[source], a=solid.a[source], basis=basis)
    first = jnp.where((fs.first_growth < 0) & (events > 0), t, fs.first_growth)
    length, tension = crack.lengths(cracks)
    record = CrackRecord(length, tension, opening(model, fr, topo, u), cracks.tip, events)
    fs = fs._replace(topology=topo, cracks=cracks, free=free, system=system, first_growth=first)
    return solid, fs, record
