"""What several test modules share: central differences (the reference every gradient
test compares against), the small scenes the fast tests build, and the bodies that tests of
several modules load: the coupling's block, the L-shape, the point-loaded cantilever, the
notched specimens of the crack tests."""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import jaxfsi
from jaxfsi.nmm import cover, crack, dynamics, elastic, fracturing, topology
from jaxfsi.nmm import cover as nmm_cover
from jaxfsi.nmm import scene as nmm_scene
from jaxfsi.nmm.discretisation import Discretisation
from jaxfsi.nmm.model import SolidModel


def central_difference(f, x: float, h: float) -> float:
    """(f(x + h) - f(x - h)) / (2 h): the derivative of a scalar function of a float, its
    error O(h^2) plus the round-off of f over h."""
    return (float(f(x + h)) - float(f(x - h))) / (2 * h)


def small_tank(**options):
    """The hydrostatic tank at dx 0.05 m, 0.3 m of water, rigid walls (60 particles): the
    fast fluid scene of the driver, gradient and pruning tests; ``options`` its keywords."""
    return jaxfsi.scenes.hydrostatic_tank(**{"dx": 0.05, "depth": 0.3, "walls": "rigid", **options})


def water_column(delta_sph=True, observers=None):
    """The 0.2 m x 0.3 m water column in a 0.5 m x 0.6 m tank (dx 0.025 m, c0 15 m/s) and
    the pressure probe P1 (or ``observers``): the parameter and scene tests' fluid."""
    tank = np.array([[0.0, 0.6], [0.0, 0.0], [0.5, 0.0], [0.5, 0.6]])
    return jaxfsi.make_scene(
        "column", dx=0.025, fluid=[jaxfsi.rectangle(0.0, 0.0, 0.2, 0.3)], walls=[tank], lower=(-0.1, -0.1),
        upper=(0.6, 0.7), params=jaxfsi.Params(c0=15.0, alpha=0.05), v_ref=2.0, t_end=0.05,
        sph=jaxfsi.SPHOptions(delta_sph=delta_sph),
        observers=observers or [("p1", jaxfsi.PressureProbe(((0.0, 0.05),)))])


def block(width=1.0, height=0.2, size=0.1):
    """The 1 m x 0.2 m block below y = 0 on a 0.1 m cover, linear covers in plane strain: its
    cover and model (the coupling tests' solid, wetted on its top face)."""
    mesh = nmm_cover.structured_mesh((0, -height), (width, 0), size)
    body = nmm_cover.build_cover(mesh, jaxfsi.rectangle(0, -height, width, 0))
    model = SolidModel(order=1, plane="strain")
    return body, model


def clamped_block(cover, model):
    """The block's dynamic solid scene (E = 1 GPa, average acceleration, dt 1e-4 s), its
    bottom (y = -0.2 m) clamped."""
    fixed = np.zeros((cover.n_patches, model.dofs_per_patch), bool)
    fixed[nmm_scene.patches_on(cover, (0, -0.2), (1, -0.2))] = True
    return jaxfsi.make_solid_scene("block", cover=cover, model=model,
                                    material=elastic.Material(E=1e9, nu=0.3, rho=1000.0), fixed=fixed,
                                    scheme=dynamics.AVERAGE_ACCELERATION, dt=1e-4, t_end=0.01)


def stiffness(scene):
    """The dense stiffness matrix K = d f_int / d u of a solid scene at u = 0 (jacfwd)."""
    n, k = scene.solid.u0.shape
    model = scene.solid.structure.model

    def f(v):
        Q = scene.solid.quadrature
        return elastic.internal_force(model, scene.params, Q, v.reshape(n, k)).reshape(-1)

    return np.asarray(jax.jacfwd(f)(jnp.zeros(n * k)))


def point_loaded(base, **kw):
    """The cantilever's cover and clamp with a point load at the tip."""
    return jaxfsi.make_solid_scene(
        "point-loaded", cover=base.solid.cover, model=base.solid.structure.model, material=base.params,
        fixed=~np.asarray(base.solid.free, bool),
        loads=[(np.asarray([[1.0, 0.05]]), np.asarray([[0.0, -1e3]]))],
        probes=[("tip", (1.0, 0.05))], **kw)


#: an L-shaped body (area 3, centroid (5/6, 5/6)), concave: the cover's and the fan quadrature's tests'
L_SHAPE = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)


# The notched specimens of the crack tests (nmm/test_crack.py, quasi-static;
# nmm/test_fracturing.py, the same plate in a dynamic run).

H = 1.0 / 9.0  # mesh lines on the specimens' edges, none on the notches' lines
# the tip stress's radii: the check on the mean within 1.5 H; the direction on the mean within
# 4 H (at 2 H and 3 H the plate's path drifts two elements off its line by the far edge: the
# mesh's diagonals bias each step, and an edge crack's straight path is unstable in tension)
RADIUS, DIRECTION_RADIUS = 1.5 * H, 4 * H
RULE = fracturing.GrowthRule(RADIUS, DIRECTION_RADIUS, 1e-9)
MODEL = SolidModel(order=0, plane="stress")
# shear far off: tension governs
MATERIAL = elastic.Material(E=1.0e9, nu=0.2, rho=1.0, t0=1.0e6, cohesion=1.0e8, phi=np.radians(30.0))


class Specimen(NamedTuple):
    """A body on its cover, its free DOFs, its load points and their forces, its patch capacity."""
    body: cover.Cover
    free: jax.Array
    load: elastic.Points
    forces: jax.Array
    P: int


def specimen(width, height, supports, loads, spare=80):
    """A ``width`` x ``height`` [m] body on an H cover; ``supports``: (point, axes) pinning the
    patch of the node nearest each point; ``loads(body)``: pairs (points (n, 2), forces
    (n, 2)) [N/m]."""
    mesh = cover.structured_mesh((0.0, 0.0), (width, height), H)
    body = cover.build_cover(mesh, np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]]))
    P = body.n_patches + spare
    node = body.mesh.nodes[body.patch_node]
    fixed = np.zeros((P, 2), bool)
    for point, axes in supports:
        fixed[np.argmin(np.linalg.norm(node - np.asarray(point), axis=1)), list(axes)] = True
    free = jnp.asarray(np.where(np.arange(P)[:, None] < body.n_patches, ~fixed, False), float)
    pairs = loads(body)
    x = np.concatenate([np.reshape(p, (-1, 2)) for p, _ in pairs])
    f = np.concatenate([np.reshape(q, (-1, 2)) for _, q in pairs])
    return Specimen(body, free, elastic.probe(body, x), jnp.asarray(f), P)


def notch(spec: Specimen, mouth, tip):
    """The topology with the notch mouth -> tip cut in the step, the cracks, and the free
    mask of its patches (those it split off free like the ones they came from)."""
    spare = spec.P - spec.body.n_patches
    fr = fracturing.prepare(spec.body, MODEL, [np.array([mouth, tip])], RULE, spare_elements=spare,
                            spare_patches=spare, crack_capacity=64)
    return fr.topology, fr.cracks, spec.free[fr.source]


def solver(spec: Specimen, material=MATERIAL):
    """The notched specimen's static solve ``solve(topology, free, scale)`` and growth call
    ``grow(topology, cracks, u)``, each compiled."""
    options = dynamics.SolverOptions(rtol=1e-10)

    @jax.jit
    def solve(topo, free, scale):
        f = elastic.nodal_force(MODEL, topology.relocate(topo, spec.load), scale * spec.forces, spec.P)
        D = Discretisation(MODEL, topo.points, topo.element_patches, free)
        u, info = dynamics.static_solve(D, material, f, jnp.zeros((spec.P, 2)), options)
        return u, info.converged

    @jax.jit
    def grow(topo, cracks, u):
        return crack.grow(MODEL, material, topo, cracks, u, 1e-9, RADIUS, DIRECTION_RADIUS)

    return solve, grow


def critical_load(solve, topo, free, cracks):
    """The load factor at which the stress ahead of the tip reaches t0."""
    u, ok = solve(topo, free, 1.0)
    assert bool(ok)
    stress = crack.tip_stress(MODEL, MATERIAL, topo, u, cracks.tip[0], cracks.heading[0], RADIUS)
    return float(MATERIAL.t0[0]) / float(crack.principal(stress)[0])


def pulls(body, traction=1.0):
    """The plate's ends pulled apart by ``traction`` [Pa]."""
    def along(sign):
        return lambda s: np.stack([0 * s, sign * traction + 0 * s], axis=1)

    ends = ((1.0, 1.0), (0.0, -1.0))  # (y, direction of the pull)
    return [nmm_scene.edge_load(body, (0.0, y), (2.0, y), along(sign)) for y, sign in ends]


def notched_plate():
    """The 2 m x 1 m plate with its notch (-0.05, 0.5) -> (2 H, 0.5), pulled at both ends by a
    unit traction, held against rigid motion only (at the far edge's nodes next to the
    notch's line: the loads balance, so those supports carry nothing); and its critical
    traction [Pa]."""
    spec = specimen(2.0, 1.0, [((2.0, 4 * H), (0, 1)), ((2.0, 5 * H), (0,))], pulls)
    topo, cracks, free = notch(spec, (-0.05, 0.5), (2 * H, 0.5))
    solve, grow = solver(spec)
    return spec, topo, cracks, free, solve, grow, critical_load(solve, topo, free, cracks)
