"""Rigid and moving walls as boundary particles.

Two models, chosen by passing an object:

- :class:`VirtualParticles`, the paper's scheme (section 4, Figs. 5-6): one layer of
  virtual particles on the wall polylines, spaced by arc length so corners get no
  overlap; their pressure is the kernel-weighted mean of neighbouring fluid pressures
  (eq. 9).
- :class:`DummyParticles`, multi-layer dummy particles filling the wall to the kernel's
  depth, with the pressure extrapolation of Adami, Hu & Adams (2012, eq. 27).

Both give :class:`WallState` (positions, velocities, normals, sizes): the same object
moves with an NMM solid later, so all four are state, not constants.

The single layer cannot stand in for the missing half of the kernel as volume
particles can; it acts instead through the boundary integral that the truncated kernel
leaves out (Kulasegaram et al. 2004; Ferrand et al. 2013): each virtual particle is a
piece of boundary of length ``size`` (h = h1 + h2 of Fig. 6) with normal n, and the
fluid feels ``(p_b + p_i)/rho_i W_ib n_b size_b`` (see ``fluid.rates``). Its reaction
summed over the fluid is P_b h n_b: the paper's point load, eq. (10).
"""

import abc
import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import geometry
from . import eos
from .fluid import deepest_crossing, interpolate_pressure, wall_faces


class WallState(NamedTuple):
    """Boundary particles: x (nw, 2) [m], v (nw, 2) [m/s], normal (nw, 2) unit vectors into
    the fluid, size (nw,): the volume [m^2] of a dummy particle or the boundary length [m]
    a virtual particle stands for (per unit thickness); depth (nw,) [m]: distance below the
    wall face (0 for virtual particles, which sit on it); a (nw, 2) [m/s^2] the wall's
    acceleration (Adami's moving-wall pressure, eq. 27); reach (nw,) [m]: how far behind
    the face a fluid particle may be and still feel this particle (half the body's
    thickness behind the foot for a solid, so that each face of a thin solid acts on the
    fluid on its own side only; inf for rigid walls)."""

    x: jax.Array
    v: jax.Array
    normal: jax.Array
    size: jax.Array
    depth: jax.Array
    a: jax.Array
    reach: jax.Array


class AbstractWallModel(eqx.Module):
    """How boundary particles are laid out and how their pressure is found."""

    hydrostatic: eqx.AbstractVar[bool]
    #: True: particles are boundary pieces (surface terms); False: volume particles.
    surface: eqx.AbstractClassVar[bool]

    @abc.abstractmethod
    def layout(self, polylines, dx, depth, origin) -> WallState:
        """Boundary particles for wall ``polylines`` (fluid on their left) at spacing ``dx``;
        ``depth`` [m] is the kernel support, ``origin`` the fluid lattice origin."""

    def pressure(self, kernel, h, params, wall: WallState, fluid_x, fluid_p, fluid_rho,
                 fluid_active, idx, acceleration=None):
        """Wall pressure [Pa] (nw,) from the fluid neighbours ``idx`` (nw, K); never below 0,
        so a wall does not pull the fluid (tensile sticking); only the fluid within each
        particle's ``reach`` of its face's side counts."""
        p, _ = interpolate_pressure(
            kernel, h, params, wall.x, fluid_x, fluid_p, fluid_rho, fluid_active,
            hydrostatic=self.hydrostatic, idx=idx, acceleration=acceleration,
            faces=(wall.normal, wall.depth, wall.reach),
        )
        return jnp.maximum(p, 0.0)

    def boundary_length(self, size, dx, depth):
        """The boundary length [m] each particle of ``size`` stands for (a virtual
        particle's own; a dummy particle's volume over its layers' thickness, ``depth`` [m]
        the kernel support)."""
        return size

    def density(self, params, p_wall):
        """Wall-particle density [kg/m^3] from its pressure, by the inverse of eq. (7)."""
        return eos.density(p_wall, params.rho0, params.c0)


class VirtualParticles(AbstractWallModel):
    """The paper's single layer of virtual particles on the boundary (eqs. 9-10).

    ``hydrostatic=True`` adds the gravity term of Adami et al. to eq. (9) (the paper's
    eq. 9 as printed is ``hydrostatic=False``).
    """

    hydrostatic: bool = True
    surface = True

    def layout(self, polylines, dx, depth, origin):
        x, normals, size = self.points(polylines, dx)
        return _wall_state(x, normals, size, np.zeros(len(x)))

    @staticmethod
    def points(polylines, dx):
        """Positions (k, 2) [m], normals (k, 2) and boundary lengths (k,) [m] (host, float64)."""
        sampled = [geometry.sample_by_arc_length(line, dx) for line in polylines]
        return (np.concatenate([p for p, _, _ in sampled]), np.concatenate([n for _, n, _ in sampled]),
                np.concatenate([np.full(len(p), h) for p, _, h in sampled]))


class DummyParticles(AbstractWallModel):
    """Multi-layer dummy particles (Adami, Hu & Adams 2012) on the fluid's lattice.

    Lattice points outside the fluid within ``n_layers`` spacings of a wall (default: the
    kernel support rounded up) become dummy particles of volume dx^2; corners are filled
    by the lattice itself, so they are neither empty nor doubled (:func:`merge_layers`).
    The layers of the two faces of a body thinner than that overlap: each face keeps its
    own, and each acts on its own side's fluid (``WallState.reach``).
    """

    hydrostatic: bool = True
    n_layers: int | None = None
    surface = False

    def layout(self, polylines, dx, depth, origin):
        layers = [self.layers(line, dx, depth, origin) for line in polylines]
        x, normals, depth = merge_layers(layers, dx, origin)
        return _wall_state(x, normals, np.full(len(x), dx * dx), depth)

    def thickness(self, dx, depth):
        """The layers' thickness [m]: ``n_layers`` spacings, or the support ``depth`` [m]
        rounded up to whole spacings."""
        return (self.n_layers or int(math.ceil(depth / dx - 1e-9))) * dx

    def boundary_length(self, size, dx, depth):
        return size / self.thickness(dx, depth)

    def layers(self, polyline, dx, depth, origin):
        """The lattice points behind one polyline: positions (k, 2) [m], the normals of
        their nearest segments (k, 2) and their depths below it (k,) [m]."""
        thickness = self.thickness(dx, depth)
        line = np.asarray(polyline, np.float64)
        lo, hi = line.min(axis=0) - thickness, line.max(axis=0) + thickness
        points = geometry.lattice(lo, hi, dx, origin)
        dist, side = geometry.distance_to_polyline(points, line)
        keep = (dist <= thickness) & (side < 0)
        return points[keep], _nearest_normals(points[keep], line), dist[keep]


#: the wall models by name: "virtual" (the paper's single layer, eq. 9), "dummy" (Adami et al.)
WALL_MODELS = {"virtual": VirtualParticles(), "dummy": DummyParticles()}


def merge_layers(layers, dx, origin):
    """The dummy particles (x, normal, depth) of the ``layers`` (x, normal, depth) of several
    polylines: a lattice point is one particle, of the nearest face (a tie: the first
    polyline's), except that the opposite faces of a thin body each keep their own."""
    order = np.argsort(np.concatenate([d for _, _, d in layers]), kind="stable")
    x, normals, depth = (np.concatenate([layer[k] for layer in layers])[order] for k in range(3))
    key = np.round((x - np.asarray(origin)) / dx * 2.0).astype(np.int64)
    _, first, group = np.unique(key, axis=0, return_index=True, return_inverse=True)
    first = first[group.ravel()]
    keep = (first == np.arange(len(x))) | (np.sum(normals * normals[first], axis=1) < -0.5)
    return x[keep], normals[keep], depth[keep]


def _nearest_normals(points, line):
    seg = np.diff(line, axis=0)
    normals = np.stack([-seg[:, 1], seg[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    d = [geometry.distance_to_polyline(points, line[i:i + 2])[0] for i in range(len(seg))]
    return normals[np.argmin(np.stack(d, axis=1), axis=1)]


def _wall_state(x, normals, size, depth):
    dtype = jnp.result_type(float)
    x = jnp.asarray(x, dtype)
    return WallState(x, jnp.zeros_like(x), jnp.asarray(normals, dtype), jnp.asarray(size, dtype),
                     jnp.asarray(depth, dtype), jnp.zeros_like(x), jnp.full(len(x), jnp.inf, dtype))


def crossing(x, wall: WallState, idx_wall, n_fluid, spacing):
    """The deepest wall-face crossing of each fluid particle at x (nf, 2) among the wall
    rows' listed fluid neighbours ``idx_wall`` (n_wall, K) (indices below ``n_fluid``):
    ``(s (nf,) [m], row (nf,))``, the crossing (:func:`fluid.wall_faces`, within each wall
    particle's ``reach``; <= 0: none) and the wall row of that face (n_wall for none). The
    rates' own pairs give the same (``fluid.Rates.crossing``) when they are evaluated at
    x; this is for when not."""
    listed = idx_wall < n_fluid
    i = jnp.where(listed, idx_wall, 0)
    dx, dy = x[i, 0] - wall.x[:, 0, None], x[i, 1] - wall.x[:, 1, None]
    nx, ny, depth = wall.normal[:, 0, None], wall.normal[:, 1, None], wall.depth[:, None]
    behind, along2, face = wall_faces(dx, dy, nx, ny, depth, listed, spacing)
    return deepest_crossing(behind, along2, face & (behind < wall.reach[:, None]), spacing, idx_wall, n_fluid)


def keep_out(x, v, wall: WallState, s, row, margin):
    """Fluid particles put back on the fluid side of the wall faces (a kinematic
    constraint after the position update, so no particle is ever inside a wall or solid).

    x, v (nf, 2) the fluid after the step; ``s, row`` its crossings (:func:`crossing`): a
    particle with s > 0 moves back along its face's normal n by s + ``margin`` [m] and
    loses the velocity into the wall relative to it. Returns ``(x, v, dv)``, dv (nf, 2)
    [m/s] the velocity change (its momentum is the wall's reaction).
    """
    n_wall = wall.x.shape[0]
    out = s > 0
    row = jnp.minimum(row, n_wall - 1)
    n = wall.normal[row]
    x = jnp.where(out[:, None], x + (jnp.where(out, s, 0.0) + margin)[:, None] * n, x)
    into = jnp.sum((v - wall.v[row]) * n, axis=1)
    dv = jnp.where((out & (into < 0))[:, None], -into[:, None] * n, 0.0)
    return x, v + dv, dv
