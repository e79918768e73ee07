"""Virtual particles on a solid's wetted boundary (paper section 4): built, moved with
the solid, and the loads they carry back to it.

Each virtual particle is a material point of the solid (a point of a manifold element,
located once on the host): its position and velocity are the solid's, x = X + u(X),
v = du/dt(X) (eq. 8), and its normal is the reference normal carried by the deformation,
n = F^-T N / |F^-T N|. To the fluid it is a boundary piece of length h like a rigid wall's
virtual particle (``sph/walls.py``); its pressure is eq. 9. Back to the solid goes a
point load per particle, spread through the weight functions, by one of two models:

- ``"pressure"``: the paper's F = -P h n (eq. 10, on the solid, n into the fluid);
- ``"reaction"``: minus the sum of the pair forces this particle puts on its fluid
  neighbours (``fluid.rates(..., reactions=True)``), so the momentum the fluid gains is
  exactly what the solid loses (to round-off).

A cracking solid's faces: the interface keeps ``per_face`` virtual
particles on each face of every spare slot's cut chord (:func:`with_crack_faces`), laid
out in the step from the current topology (:func:`in_pieces`). Each stands for its share
of the chord and acts on the fluid only where the crack there is open wider than
``face_opening`` (the particle spacing): then the fluid can enter and push on the faces.
Closed, it has no length (no force either way) and no reach (it keeps no fluid out), so
the rows cost a fixed number of wall particles and never change a shape.
"""

import abc
import dataclasses
import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..nmm import elastic, topology
from ..nmm.cover import Cover
from ..sph.walls import VirtualParticles, WallState, merge_layers


def pressure_loads(wall: WallState, p):
    """Eq. (10): the force F = -P h n [N/m] (nv, 2) of the fluid on the solid at each
    virtual particle (n into the fluid)."""
    return -(p * wall.size)[:, None] * wall.normal


class Loads(NamedTuple):
    """What the fluid's last rate evaluation left at the virtual particles: pressure p
    (nv,) [Pa] (eq. 9) and the reaction (nv, 2) [N/m] of the pair forces they exerted."""

    pressure: Float[Array, " n_virtual"]
    reaction: Float[Array, "n_virtual 2"]


class AbstractLoadModel(eqx.Module):
    """How the fluid loads the solid: point forces at its virtual particles from what the
    fluid's last rate evaluation left there."""

    name: eqx.AbstractClassVar[str]
    #: the keep-out's push on a fluid particle is the solid's too (momentum balanced)
    takes_pushes: eqx.AbstractClassVar[bool]

    @abc.abstractmethod
    def forces(self, wall: WallState, loads: Loads):
        """Point forces (nv, 2) [N/m] on the solid at the virtual rows ``wall``."""

    def check(self, wall_model) -> None:
        """Refuse a wall model this load model cannot read."""


class PressureLoads(AbstractLoadModel):
    """The paper's eq. (10): F = -P h n at each virtual particle (boundary pieces only)."""

    name = "pressure"
    takes_pushes = False

    def forces(self, wall, loads):
        return pressure_loads(wall, loads.pressure)

    def check(self, wall_model):
        if not wall_model.surface:
            raise ValueError("eq. 10 (load_model='pressure') needs virtual particles on the boundary; "
                             "dummy particles load the solid by their reactions (load_model='reaction')")


class ReactionLoads(AbstractLoadModel):
    """Minus the sum of the pair forces each boundary particle puts on its fluid neighbours
    (``fluid.rates(..., reactions=True)``) and of the keep-out's pushes: the momentum the
    fluid gains is what the solid loses, to round-off (any wall model)."""

    name = "reaction"
    takes_pushes = True

    def forces(self, wall, loads):
        return loads.reaction


#: the load models by name
LOAD_MODELS = {"pressure": PressureLoads(), "reaction": ReactionLoads()}


class Interface(eqx.Module):
    """The boundary particles of a solid: ``points`` (the material points of their feet
    on the wetted boundary, in the manifold elements), the feet's reference positions
    ``x0`` (nv, 2) [m], unit normals ``normal0`` (nv, 2) into the fluid, ``size`` (nv,)
    (the boundary length [m] a virtual particle stands for, or a dummy particle's volume
    [m^2]) and ``depth`` (nv,) [m] of the particle below its foot (0 for virtual
    particles); ``reach`` (nv,) [m] half the body's thickness behind the foot (fluid
    farther behind the face belongs to the body's other side, ``WallState.reach``);
    ``added_mass``: element matrices (ne, 3k, 3k) [kg/m] of the fluid mass
    the wall law moves with the boundary (:func:`added_mass`), or None; ``impedance``:
    element matrices [kg/(m s)] of the fluid's acoustic impedance on it (:func:`impedance`),
    or None. The last
    ``n_faces`` rows stand on crack faces (:func:`with_crack_faces`), ``per_face`` a face
    of a cut chord, acting where the crack is open wider than ``face_opening`` [m].
    How the exchange runs: ``load_model`` (:data:`LOAD_MODELS`), ``load_relaxation`` w
    (the solid's load w times the fluid's new one plus (1 - w) times its last) and
    ``interface_impedance`` (the fluid's acoustic impedance taken implicitly)."""

    points: elastic.Points
    x0: jax.Array
    normal0: jax.Array
    size: jax.Array
    depth: jax.Array
    reach: jax.Array
    added_mass: jax.Array | None = None
    impedance: jax.Array | None = None
    n_faces: int = eqx.field(static=True, default=0)
    per_face: int = eqx.field(static=True, default=0)
    face_opening: float = eqx.field(static=True, default=0.0)
    load_model: AbstractLoadModel = eqx.field(static=True, default=PressureLoads())
    load_relaxation: float = eqx.field(static=True, default=1.0)
    interface_impedance: bool = eqx.field(static=True, default=False)

    @property
    def n_virtual(self) -> int:
        return int(self.x0.shape[0])


def interface(cover: Cover, wetted, dx, wall_model=None, support=None, origin=(0.0, 0.0)) -> Interface:
    """Boundary particles of the solid along its ``wetted`` polylines (the fluid on their
    left), their feet located in the cover (host). The paper's virtual particles (default)
    sit every ``dx`` of arc length on the polylines (Fig. 6: none doubled at corners); a
    :class:`~jaxfsi.sph.walls.DummyParticles` model puts layers on the fluid's lattice
    (``origin``) to the kernel ``support`` [m] behind them, each on the normal through a
    foot on the boundary (so a solid thinner than the support still gets them all); those
    whose foot is off the body are left out before the polylines' layers are merged (a
    polyline left with none raises: one wrapped round a body thinner than dx). Each
    acts on the fluid within half the body's thickness behind its face, so the faces of a
    thin solid can all be wetted without reaching through it. A polyline off the body
    raises."""
    lines = []
    for line in wetted:
        line = np.asarray(line, np.float64)
        if line.ndim != 2 or line.shape[1] != 2 or len(line) < 2:
            raise ValueError(f"a wetted boundary must be a polyline of shape (m >= 2, 2), got {line.shape}")
        lines.append(line)
    x, normal, size = VirtualParticles.points(lines, dx)
    try:
        elastic.probe(cover, x)
    except ValueError as err:
        raise ValueError(f"a wetted polyline leaves the solid's boundary: {err}") from None
    depth = np.zeros(len(x))
    if not (wall_model is None or wall_model.surface):
        layers = []  # each polyline's layers with their foot on the body, then merged
        for line in lines:
            x, normal, depth = wall_model.layers(line, dx, support, origin)
            on_body = cover.contains(x + depth[:, None] * normal)
            if not np.any(on_body):
                raise ValueError(f"the wetted polyline from {line[0].tolist()} to {line[-1].tolist()} gets "
                                 "no dummy particle behind it (a body thinner than dx wetted on more than "
                                 "one side: give each face a polyline of its own)")
            layers.append((x[on_body], normal[on_body], depth[on_body]))
        x, normal, depth = merge_layers(layers, dx, origin)
        size = np.full(len(x), dx * dx)
    feet = x + depth[:, None] * normal
    reach = 0.5 * cover.thickness(feet, -normal)
    dtype = jnp.result_type(float)
    fields = (feet, normal, size, depth, reach)
    return Interface(elastic.probe(cover, feet), *(jnp.asarray(a, dtype) for a in fields))


def with_crack_faces(iface: Interface, cover: Cover, topo: topology.Topology, dx) -> Interface:
    """``iface`` with rows for the crack faces of a cracking solid (topology ``topo``): two
    faces a spare slot, each with ceil(longest triangle edge / dx) virtual particles, so
    that any cut chord gets one every dx at least. Until a slot is cut its rows wait, with
    no length and no reach, at material points spread through the body (so they crowd no
    cell of the neighbour search); :func:`in_pieces` moves them onto the chords."""
    nodes, triangles = np.asarray(topo.nodes), np.asarray(topo.triangles)
    edges = nodes[triangles] - nodes[np.roll(triangles, -1, axis=1)]
    per_face = max(int(math.ceil(float(np.max(np.linalg.norm(edges, axis=-1))) / dx)), 1)
    n = 2 * per_face * (topo.element_triangle.shape[0] - topo.cover_elements)
    if n == 0:
        return iface
    quadrature, weight, _ = cover.quadrature(2)  # interior points (host, float64)
    quadrature = quadrature[weight > 0]
    waiting = quadrature[np.linspace(0, len(quadrature) - 1, n).round().astype(int)]
    points = jax.tree.map(lambda a, b: jnp.concatenate([a, b.astype(a.dtype)]), iface.points,
                          elastic.probe(cover, waiting))
    dtype = iface.x0.dtype
    grow = lambda a, b: jnp.concatenate([a, jnp.asarray(b, dtype)])  # noqa: E731
    zero = np.zeros(n)
    return dataclasses.replace(
        iface, points=points, x0=grow(iface.x0, waiting),
        normal0=grow(iface.normal0, np.tile([1.0, 0.0], (n, 1))), size=grow(iface.size, zero),
        depth=grow(iface.depth, zero), reach=grow(iface.reach, zero), n_faces=n, per_face=per_face,
        face_opening=float(dx))


def in_pieces(model, iface: Interface, topo: topology.Topology, u) -> Interface:
    """The interface in the pieces of the current topology (traced): the feet located in
    the uncut cover moved into the pieces the cuts have made (:func:`topology.relocate`)
    and the crack-face rows on the cut chords: on a chord of length L, k = ceil(L / dx)
    of a face's ``per_face`` rows at the middles of k equal parts (the rest wait), normal
    into the crack (piece 0's along the chord's normal, piece 1's against it), each
    acting with length L / k and half the triangle's size as reach where the crack's
    normal opening there (patch DOFs u [m]) exceeds ``face_opening`` (dx)."""
    points = topology.relocate(topo, iface.points)
    if not iface.n_faces:
        return dataclasses.replace(iface, points=points)
    with jax.named_scope("crack_faces"):
        return _on_chords(model, iface, topo, u, points)


def _on_chords(model, iface: Interface, topo: topology.Topology, u, points) -> Interface:
    """:func:`in_pieces`'s crack-face rows (``points``: the feet already relocated)."""
    n, m, dx = iface.n_faces, iface.per_face, iface.face_opening
    j = jnp.arange(m)

    def sample(length):  # k = ceil(L / dx) parts; rows past k get no share
        k = jnp.clip(jnp.ceil(length / dx), 1, m)
        return (jnp.minimum(j, k - 1) + 0.5) / k, jnp.where(j < k, 1.0 / k, 0.0)

    C = topology.chords(topo, sample)
    K = C.length.shape[0]
    flat = lambda a: a.reshape((-1,) + a.shape[2:])  # noqa: E731
    jump = (elastic.displacement(model, jax.tree.map(flat, C.sides[1]), u)
            - elastic.displacement(model, jax.tree.map(flat, C.sides[0]), u)).reshape(K, m, 2)
    share = C.sides[0].weight  # (K, m): L / k, 0 for the inert rows
    is_open = (jnp.sum(jump * C.normal[:, None], axis=-1) > dx) & (share > 0)
    both = lambda a, b: jnp.stack([a, b], axis=1).reshape((n,) + a.shape[2:])  # noqa: E731  (K, 2, m) rows
    normal = jnp.broadcast_to(C.normal[:, None], (K, m, 2))
    size = jnp.where(is_open, share, 0.0)
    reach = jnp.where(is_open, 0.5 * C.h[:, None], 0.0)
    faces = (jax.tree.map(both, *C.sides), both(C.x, C.x), both(normal, -normal), both(size, size),
             both(reach, reach))
    cut = both(share > 0, share > 0)  # the rows a cut chord uses; the others wait
    rest = (points, iface.x0, iface.normal0, iface.size, iface.reach)

    def on_faces(a, b):  # the waiting rows of a slot replaced by its chord's where it is cut
        keep = a[-n:]
        mask = cut.reshape((n,) + (1,) * (keep.ndim - 1))
        return jnp.concatenate([a[:-n], jnp.where(mask, b.astype(a.dtype), keep)])

    points, x0, normal0, size, reach = jax.tree.map(on_faces, rest, faces)
    return dataclasses.replace(iface, points=points, x0=x0, normal0=normal0, size=size, reach=reach)


def added_mass(model, iface: Interface, mass, n_elements):
    """Element matrices (ne, 3k, 3k) [kg/m] of the added mass sum_k m_k N_k^T n_k n_k^T N_k:
    ``mass`` (nv,) [kg/m] the fluid mass that each boundary particle's pressure law moves
    with its normal acceleration (Adami's moving-wall term, measured by
    :func:`jaxfsi.coupling.exchange.with_matrices`), at its foot, along its normal."""
    return elastic.normal_mass_matrices(model, iface.points, mass, iface.normal0, n_elements)


def impedance(model, iface: Interface, rho0, c0, length, n_elements):
    """Element matrices (ne, 3k, 3k) [kg/(m s)] of the acoustic impedance Z = sum_k rho0 c0
    l_k N_k^T n_k n_k^T N_k of the fluid on the wetted boundary: the pressure rho0 c0 v_n
    [Pa] a compressible fluid answers a boundary's normal velocity v_n with (a plane wave's,
    the fast wet modes' limit), ``length`` l_k (nv,) [m] the boundary length each particle
    stands for (``AbstractWallModel.boundary_length``). Taken implicitly in the solid's step
    (:func:`jaxfsi.nmm.dynamics.newmark_step`), it removes the staggered coupling's
    one-step lag from that part of the load, which a structure lighter than the fluid a
    sound wave crosses in a step (rho_s t < rho0 c0 dt) cannot bear explicitly."""
    return elastic.normal_mass_matrices(model, iface.points, rho0 * c0 * length, iface.normal0, n_elements)


def virtual_wall(model, iface: Interface, u, v, a) -> WallState:
    """The boundary particles where the solid (patch DOFs u [m], v [m/s], a [m/s^2]) has put them:
    the foot moves with the solid, x = X + u(X), the normal turns with it, n = F^-T N /
    |F^-T N|, and a dummy particle stays ``depth`` behind its foot along -n."""
    disp, H = elastic.displacement_gradient(model, iface.points, u)
    F = jnp.eye(2, dtype=u.dtype) + H
    n = jnp.linalg.solve(jnp.swapaxes(F, 1, 2), iface.normal0[..., None])[..., 0]  # F^-T N
    n = n / jnp.sqrt(jnp.sum(n * n, axis=1, keepdims=True))
    velocity = elastic.displacement(model, iface.points, v)
    x = iface.x0 + disp - iface.depth[:, None] * n
    return WallState(x, velocity, n, iface.size, iface.depth, elastic.displacement(model, iface.points, a),
                     iface.reach)


def initial_pieces(solid, iface: Interface) -> Interface:
    """The interface of ``solid`` (a :class:`~jaxfsi.nmm.scene.Solid`) in its pieces at
    t = 0: a cracking solid's on its initial cracks' topology (:func:`in_pieces`)."""
    if solid.fracture is None:
        return iface
    return in_pieces(solid.structure.model, iface, solid.fracture.topology, solid.u0)


def initial_wall(solid, iface: Interface) -> WallState:
    """The boundary particles where ``solid`` starts (its u0, v0, at rest)."""
    return virtual_wall(solid.structure.model, initial_pieces(solid, iface), solid.u0, solid.v0, 0 * solid.u0)


def generalised_force(model, iface: Interface, forces, n_patches):
    """The point forces spread to the patches through the weight functions (n_patches, k)."""
    return elastic.nodal_force(model, iface.points, forces, n_patches)
