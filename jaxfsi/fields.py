"""What a saved frame holds, by name (host numpy arrays): the fluid's particles, the
boundary particles (rigid walls, then a coupled solid's virtual particles) and the
solid's manifold elements with their displacement and stress; a cracking solid's
stress at its quadrature points and its crack segments."""

import jax
import numpy as np

from .nmm import elastic, topology
from .scene import Scene
from .sph import eos
from .step import solid_params


def von_mises(sxx, syy, sxy):
    """The in-plane von Mises stress sqrt(sxx^2 - sxx syy + syy^2 + 3 sxy^2) [Pa]."""
    return np.sqrt(sxx**2 - sxx * syy + syy**2 + 3.0 * sxy**2)


class Mesh:
    """The solid's manifold elements as polygons (the cover's element rings): their
    vertices (V, 2) [m], the vertex count of each element, and how to evaluate the
    displacement at the vertices and the element means of the stress."""

    def __init__(self, scene: Scene):
        self.solid, cover = scene.solid, scene.solid.cover
        rings = [r[0] for r in cover.element_rings]
        self.counts = np.array([len(r) for r in rings])
        self.vertices = np.concatenate(rings)
        owner = np.repeat(np.arange(cover.n_elements), self.counts)
        self.at_vertices = elastic.points(cover, self.vertices, owner)
        q = self.solid.quadrature
        self.weight, self.element = np.asarray(q.weight), np.asarray(q.element)
        self.area = np.bincount(self.element, self.weight, cover.n_elements)
        self.size = float(np.max(np.ptp(self.vertices, axis=0)))

    def displacement(self, u) -> np.ndarray:
        """u (V, 2) [m] at the vertices for patch DOFs u."""
        return np.asarray(elastic.displacement(self.solid.structure.model, self.at_vertices, u))

    def stress(self, material, u) -> np.ndarray:
        """The element means (E, 3) of sigma_xx, sigma_yy, sigma_xy [Pa] for patch DOFs u."""
        s = np.asarray(elastic.stress(self.solid.structure.model, material, self.solid.quadrature, u))
        n = self.solid.cover.n_elements
        parts = (s[:, 0, 0], s[:, 1, 1], s[:, 0, 1])
        return np.stack([np.bincount(self.element, self.weight * c, n) / self.area for c in parts], axis=1)


def frame(scene: Scene, params, state, mesh: Mesh | None) -> dict:
    """The frame of ``state``: ``t`` [s]; the fluid's ``fluid_x`` [m], ``fluid_v`` [m/s],
    ``fluid_p`` [Pa], ``fluid_rho`` [kg/m^3], ``fluid_active``; ``wall_x``, ``wall_v``
    (rigid walls first, then virtual particles); the solid's patch DOFs ``solid_u``,
    ``solid_v``, and on ``mesh`` its ``solid_node_u`` [m], ``solid_stress`` (E, 3) [Pa]
    and ``solid_von_mises`` [Pa]; cracking, at its quadrature points (capacity; those
    in use ``crack_points_used``) ``crack_points_x`` [m] and ``crack_points_stress`` (n, 3)
    [Pa], and its ``crack_segments`` (capacity, 2, 2) [m] (in use where ``crack_owner`` >= 0)."""
    out = {"t": np.asarray(float(state.t))}
    if scene.fluid is not None:
        f = state.fluid
        out.update({"fluid_x": f.x, "fluid_v": f.v, "fluid_rho": f.rho, "fluid_active": f.active,
                    "fluid_p": eos.pressure(f.rho, params.rho0, params.c0)})
    if state.wall is not None:
        out.update({"wall_x": state.wall.x, "wall_v": state.wall.v})
    if scene.solid is not None:
        material = solid_params(scene.parts, params)
        u = state.solid.motion.u
        out.update({"solid_u": u, "solid_v": state.solid.motion.v})
        fracture = state.solid.fracture
        if fracture is None:
            s = mesh.stress(material, u)
            out.update({"solid_node_u": mesh.displacement(u), "solid_stress": s,
                        "solid_von_mises": von_mises(*s.T)})
        else:
            fs = jax.device_get(fracture)
            points = fs.topology.points
            s = np.asarray(elastic.stress(scene.solid.structure.model, material, points, u))
            out.update({"crack_points_x": topology.positions(fs.topology, points),
                        "crack_points_used": np.asarray(points.weight) > 0,
                        "crack_points_stress": np.stack([s[:, 0, 0], s[:, 1, 1], s[:, 0, 1]], axis=1),
                        "crack_segments": fs.cracks.segments, "crack_owner": fs.cracks.owner})
    return {k: np.asarray(v) for k, v in out.items()}


def boundary_counts(scene: Scene) -> tuple[int, int]:
    """``(rigid, virtual)``: the boundary rows of rigid walls and of a coupled solid."""
    if scene.fluid is None:
        return 0, 0
    virtual = 0 if scene.interface is None else scene.interface.n_virtual
    return scene.fluid.structure.n_wall - virtual, virtual
