"""NMM displacement field, strain energy, mass and loads (paper eq. 8), matrix-free.

The displacement on a manifold element is u(x) = sum_i w_i(x) u_i(x) over the three
physical patches covering it (eq. 8), w_i the linear weight function of patch i's node.
Cover functions u_i: constant (the paper; 2 DOF a patch) or first order,
u_i(x) = d_i + A_i (x - x_i) (6 DOF a patch), which removes the shear locking of
constant covers in bending. Everything is evaluated at :class:`Points`: the simplex
quadrature points of the manifold elements, or any probe or load point.

Forces are gradients of energies, so the stiffness is never assembled: f_int = dPi/du,
K v = f_int(v) for linear elasticity and the JVP of f_int for St. Venant-Kirchhoff.
"""

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .cover import Cover
from .model import SolidModel

#: name -> (test on the value, what the value must be): the ranges of a :class:`Material`'s
#: leaves, checked on construction and by :func:`jaxfsi.params.validate`
MATERIAL_RULES = {
    "E": (lambda v: v > 0, "positive (Young's modulus [Pa])"),
    "nu": (lambda v: (v >= 0) & (v < 0.5), "in [0, 0.5) (Poisson's ratio)"),
    "rho": (lambda v: v > 0, "positive (density [kg/m^3])"),
    "damping": (lambda v: v >= 0, "non-negative (mass-proportional damping rate [1/s])"),
    "gravity": (lambda v: v == v, "finite"),
    "t0": (lambda v: v > 0, "positive (tensile strength [Pa])"),
    "cohesion": (lambda v: v > 0, "positive (cohesion [Pa])"),
    "phi": (lambda v: (v >= 0) & (v < 0.5 * np.pi), "in [0, pi/2) (friction angle [rad])"),
}


class Material(eqx.Module):
    """Differentiable solid parameters, one entry per material: E (n,) [Pa], nu (n,)
    Poisson's ratio [-], rho (n,) [kg/m^3], damping (n,) [1/s]: the rate a of Rayleigh
    mass-proportional damping C = a M (each mode's amplitude decays as exp(-a t / 2);
    used where the model has ``damping=True``); gravity (2,) [m/s^2] (None, no leaf: a
    coupled solid takes the fluid's ``Params.gravity``, a solid alone is weightless); for a body that may
    crack, its strength per material: tensile strength t0 [Pa], cohesion [Pa] and friction
    angle phi [rad] (None, and no leaves, otherwise)."""

    E: jax.Array
    nu: jax.Array
    rho: jax.Array
    damping: jax.Array
    gravity: jax.Array
    t0: jax.Array | None
    cohesion: jax.Array | None
    phi: jax.Array | None

    def __init__(self, *, E, nu, rho, damping=0.0, gravity=None, t0=None, cohesion=None, phi=None,
                 dtype=None):
        dtype = dtype or jnp.result_type(float)
        E, nu, rho = (np.atleast_1d(np.asarray(v, np.float64)) for v in (E, nu, rho))
        damping = np.broadcast_to(np.asarray(damping, np.float64), E.shape)
        if not (E.shape == nu.shape == rho.shape):
            raise ValueError("E, nu and rho need one value per material")
        values = {"E": E, "nu": nu, "rho": rho, "damping": damping}
        if gravity is not None:
            values["gravity"] = np.asarray(gravity, np.float64)
            if values["gravity"].shape != (2,):
                raise ValueError(f"gravity must be a vector (gx, gy) [m/s^2], got {gravity!r}")
        strength = {"t0": t0, "cohesion": cohesion, "phi": phi}
        given = [v is not None for v in strength.values()]
        if any(given) and not all(given):
            raise ValueError("a strength needs all of t0, cohesion and phi (or none)")
        if all(given):
            values.update({n: np.broadcast_to(np.asarray(v, np.float64), E.shape)
                           for n, v in strength.items()})
        for name, value in values.items():
            test, what = MATERIAL_RULES[name]
            if not np.all(test(value) & np.isfinite(value)):
                raise ValueError(f"{name} must be finite and {what}, got {value.tolist()}")
        for name in MATERIAL_RULES:
            setattr(self, name, jnp.asarray(values[name], dtype) if name in values else None)

    @property
    def names(self) -> tuple[str, ...]:
        """The names of the leaves this material has (the strength's where it has one)."""
        return tuple(n for n in MATERIAL_RULES if getattr(self, n) is not None)

    def replace(self, **values) -> "Material":
        """A copy with some fields set, e.g. ``material.replace(E=1e7)`` (cast to the
        field's dtype and shape, so a compiled run is reused)."""
        out = self
        for name, value in values.items():
            if name not in self.names:
                raise ValueError(f"the parameters have no {name!r}; they have {', '.join(self.names)}")
            old = getattr(self, name)
            value = jnp.broadcast_to(jnp.asarray(value, old.dtype), old.shape)
            out = eqx.tree_at(lambda m, name=name: getattr(m, name), out, value)
        return out

    def with_gravity(self, gravity) -> "Material":
        """A copy whose gravity is ``gravity`` (2,) [m/s^2], set or not before."""
        value = jnp.asarray(gravity, self.rho.dtype)
        return eqx.tree_at(lambda m: m.gravity, self, value, is_leaf=lambda x: x is None)

    def damping_material(self) -> "Material":
        """The material whose mass matrix is the damping matrix C = damping M (density
        rho * damping [kg/(m^3 s)])."""
        return eqx.tree_at(lambda m: m.rho, self, self.rho * self.damping)


class Points(eqx.Module):
    """Points in manifold elements, with what the field needs there: patches (n, 3),
    weight-function values w (n, 3) and gradients dw (n, 3, 2) [1/m], offsets from the
    patches' nodes rel (n, 3, 2) [m], quadrature weight (n,) [m^2] (1 for probes),
    material index (n,), manifold element (n,)."""

    patches: jax.Array
    w: jax.Array
    dw: jax.Array
    rel: jax.Array
    weight: jax.Array
    material: jax.Array
    element: jax.Array

    @property
    def n(self):
        return self.w.shape[0]


def points(cover: Cover, x, element, weight=None) -> Points:
    """:class:`Points` at positions x (n, 2) [m] in the given manifold elements."""
    x = np.asarray(x, np.float64).reshape(-1, 2)
    element = np.asarray(element, np.int64)
    t = cover.element_triangle[element]
    W = cover.weights[t]  # (n, 3, 3)
    w = W[:, :, 0] + np.einsum("nkc,nc->nk", W[:, :, 1:], x)
    rel = x[:, None, :] - cover.mesh.nodes[cover.mesh.triangles[t]]
    weight = np.ones(len(x)) if weight is None else np.asarray(weight, np.float64)
    dtype = jnp.result_type(float)
    return Points(jnp.asarray(cover.element_patches[element], jnp.int32), jnp.asarray(w, dtype),
                  jnp.asarray(W[:, :, 1:], dtype), jnp.asarray(rel, dtype), jnp.asarray(weight, dtype),
                  jnp.asarray(cover.element_material[element], jnp.int32), jnp.asarray(element, jnp.int32))


def points_in_triangle(weights, corners, patches, material, element, x, weight) -> Points:
    """:class:`Points` at x (n, 2) [m] in one manifold element of the triangle with weight
    functions ``weights`` (3, 3) (w_k = weights[k] . (1, x, y)) and corner nodes
    ``corners`` (3, 2): traced, for pieces made in the step (a crack's cut); ``patches``
    (3,), ``material``, ``element`` its indices, ``weight`` (n,) [m^2]."""
    n = x.shape[0]
    w = weights[None, :, 0] + jnp.einsum("kc,nc->nk", weights[:, 1:], x)
    return Points(jnp.broadcast_to(patches, (n, 3)).astype(jnp.int32), w,
                  jnp.broadcast_to(weights[:, 1:], (n, 3, 2)), x[:, None, :] - corners[None],
                  weight, jnp.full(n, material, jnp.int32), jnp.full(n, element, jnp.int32))


def quadrature_points(cover: Cover, model: SolidModel) -> Points:
    """The simplex quadrature of every manifold element, exact for the mass integrand."""
    x, weight, element = cover.quadrature(model.degree)
    return points(cover, x, element, weight)


def spare_points(P: Points, n_elements, spare, per_element):
    """``P`` followed by ``per_element`` zero-weight points for each spare element."""
    n = spare * per_element
    if n == 0:
        return P
    element = n_elements + np.repeat(np.arange(spare), per_element)
    pad = Points(
        jnp.zeros((n, 3), P.patches.dtype), jnp.zeros((n, 3), P.w.dtype), jnp.zeros((n, 3, 2), P.w.dtype),
        jnp.zeros((n, 3, 2), P.w.dtype), jnp.zeros((n,), P.w.dtype), jnp.zeros((n,), P.material.dtype),
        jnp.asarray(element, P.element.dtype))
    return jax.tree.map(lambda a, b: jnp.concatenate([a, b]), P, pad)


def probe(cover: Cover, x) -> Points:
    """:class:`Points` at arbitrary positions x (n, 2) of the body (located on the host)."""
    x = np.asarray(x, np.float64).reshape(-1, 2)
    return points(cover, x, cover.locate(x))


def _local(model, P: Points, u):
    """Displacement (n, 2) and its gradient H_ab = du_a/dx_b (n, 2, 2) at the points."""
    U = u[P.patches]  # (n, 3, k)
    if model.order == 0:
        disp = jnp.einsum("nk,nka->na", P.w, U)
        H = jnp.einsum("nka,nkb->nab", U, P.dw)
        return disp, H
    d, A = U[..., :2], U[..., 2:].reshape(U.shape[:2] + (2, 2))
    ui = d + jnp.einsum("nkab,nkb->nka", A, P.rel)
    disp = jnp.einsum("nk,nka->na", P.w, ui)
    H = jnp.einsum("nka,nkb->nab", ui, P.dw) + jnp.einsum("nk,nkab->nab", P.w, A)
    return disp, H


def displacement(model, P: Points, u):
    """u(x) (n, 2) [m] at the points (eq. 8)."""
    return _local(model, P, u)[0]


def displacement_gradient(model, P: Points, u):
    """u(x) (n, 2) [m] and H = du/dX (n, 2, 2) at the points."""
    return _local(model, P, u)


def rigid_modes(x, dofs_per_patch: int):
    """The three rigid-body motions (x, y translation, rotation about the origin of x) as
    patch DOFs (n_patches, k, 3), x (n_patches, 2) the patch nodes (host, numpy). Linear
    covers rotate their gradient too: A = [[0, -1], [1, 0]]."""
    x = np.asarray(x, np.float64)
    modes = np.zeros((x.shape[0], dofs_per_patch, 3))
    modes[:, 0, 0] = 1.0
    modes[:, 1, 1] = 1.0
    modes[:, 0, 2], modes[:, 1, 2] = -x[:, 1], x[:, 0]
    if dofs_per_patch == 6:
        modes[:, 3, 2], modes[:, 4, 2] = -1.0, 1.0
    return modes


def _energy_density(model, material: Material, mat, H):
    lam, mu = model.plane.lame(material)
    e = model.kinematics.strain(H)
    tr = e[:, 0, 0] + e[:, 1, 1]
    return mu[mat] * jnp.sum(e * e, axis=(1, 2)) + 0.5 * lam[mat] * tr ** 2


def strain_energy(model, material, P: Points, u):
    """Pi_int = sum_q w_q psi(E(u)) [J/m] (per unit thickness)."""
    _, H = _local(model, P, u)
    return jnp.sum(P.weight * _energy_density(model, material, P.material, H))


def internal_force(model, material, P: Points, u):
    """f_int = dPi_int/du (n_patches, k) [N/m]."""
    return jax.grad(strain_energy, argnums=3)(model, material, P, u)


def kinetic_energy(model, material, P: Points, v, lumped=None):
    """T = 1/2 int rho |v|^2 [J/m]; with a lumped mass vector, 1/2 m v^2."""
    if lumped is not None:
        return 0.5 * jnp.sum(lumped * v * v)
    vel = displacement(model, P, v)
    return 0.5 * jnp.sum(P.weight * material.rho[P.material] * jnp.sum(vel * vel, axis=1))


def mass_times(model, material, P: Points, v, lumped=None):
    """M v (n_patches, k) [kg m/s^2 per ...]: consistent, or lumped when given."""
    if lumped is not None:
        return lumped * v
    return jax.grad(kinetic_energy, argnums=3)(model, material, P, v)


def lumped_mass(model, material, P: Points, n_patches):
    """Row-sum lumped mass (n_patches, 2) [kg/m]: m_i = int rho w_i (constant covers)."""
    m = jnp.zeros(n_patches, P.w.dtype).at[P.patches].add(
        (P.weight * material.rho[P.material])[:, None] * P.w)
    return jnp.stack([m, m], axis=1)


def work(model, P: Points, forces, u):
    """External work sum_k F_k . u(x_k) [J/m] of forces (n, 2) at the points."""
    return jnp.sum(forces * displacement(model, P, u))


def nodal_force(model, P: Points, forces, n_patches):
    """Generalised force of point forces (n, 2) [N/m] at the points, spread through the
    weight functions (the coupling's point loads, eq. 10)."""
    zero = jnp.zeros((n_patches, model.dofs_per_patch), forces.dtype)
    return jax.grad(work, argnums=3)(model, P, forces, zero)


def gravity_force(model, material, P: Points, n_patches):
    """Generalised body force of gravity rho g over the body [N/m]."""
    if material.gravity is None:  # weightless
        return jnp.zeros((n_patches, model.dofs_per_patch), material.rho.dtype)
    forces = (P.weight * material.rho[P.material])[:, None] * material.gravity[None, :]
    return nodal_force(model, P, forces, n_patches)


def element_matrices(model, material, P: Points, u, n_elements, stiffness_coef=1.0, mass_coef=0.0):
    """Local matrices (ne, 3k, 3k) of stiffness_coef K_T(u) + mass_coef M (consistent
    mass), from the Hessian of each quadrature point's energy, summed per manifold
    element (points of an element are contiguous). K_T is the tangent at u (constant for
    linear elasticity)."""
    k = model.dofs_per_patch

    def point_energy(U, one):
        Pq = jax.tree.map(lambda a: a[None], one)
        Pq = eqx.tree_at(lambda p: p.patches, Pq, jnp.arange(3, dtype=jnp.int32)[None])
        return (stiffness_coef * strain_energy(model, material, Pq, U)
                + mass_coef * kinetic_energy(model, material, Pq, U))

    def hessian(one):
        return jax.hessian(point_energy)(u[one.patches], one).reshape(3 * k, 3 * k)

    Hq = jax.vmap(hessian)(P)
    return jax.ops.segment_sum(Hq, P.element, n_elements, indices_are_sorted=True)


def normal_mass_matrices(model, P: Points, mass, normal, n_elements):
    """Local matrices (ne, 3k, 3k) of the boundary mass sum_k m_k N_k^T n_k n_k^T N_k: point
    masses ``mass`` (n,) [kg/m] at the points that move with the solid along their unit
    ``normal`` (n, 2) only (the coupling's added mass), summed per manifold element."""
    k = model.dofs_per_patch

    def point_energy(U, one, m, n):
        Pq = jax.tree.map(lambda a: a[None], one)
        Pq = eqx.tree_at(lambda p: p.patches, Pq, jnp.arange(3, dtype=jnp.int32)[None])
        return 0.5 * m * jnp.sum(displacement(model, Pq, U)[0] * n) ** 2

    def hessian(one, m, n):
        U = jnp.zeros((3, k), mass.dtype)
        return jax.hessian(point_energy)(U, one, m, n).reshape(3 * k, 3 * k)

    Hq = jax.vmap(hessian)(P, mass, normal)
    return jax.ops.segment_sum(Hq, P.element, n_elements)


def apply_elements(A, element_patches, v):
    """sum_e A_e v_e scattered to the patches: the matrix-free product (n_patches, k)."""
    ne = element_patches.shape[0]
    out = jnp.einsum("eij,ej->ei", A, v[element_patches].reshape(ne, -1))
    return jnp.zeros_like(v).at[element_patches].add(out.reshape(ne, 3, -1))


class Pattern(NamedTuple):
    """Which patches couple: ``neighbors`` (n_patches, m), the patches sharing a manifold
    element with each (padded with n_patches), and ``slots`` (ne, 3, 3), the column of
    row element_patches[e, a] where element e's block (a, b) lands."""

    neighbors: jax.Array
    slots: jax.Array


def pattern(element_patches, n_patches) -> Pattern:
    """The :class:`Pattern` of a cover's elements (host, numpy; from the topology only)."""
    el = np.asarray(element_patches, np.int64)
    rows = np.broadcast_to(el[:, :, None], el.shape + (3,))
    keys = (rows * n_patches + el[:, None, :]).ravel()
    pairs = np.unique(keys)
    counts = np.bincount(pairs // n_patches, minlength=n_patches)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    column = np.arange(pairs.size) - start[pairs // n_patches]
    neighbors = np.full((n_patches, int(counts.max())), n_patches, np.int32)
    neighbors[pairs // n_patches, column] = pairs % n_patches
    slots = column[np.searchsorted(pairs, keys)].reshape(el.shape + (3,))
    return Pattern(jnp.asarray(neighbors), jnp.asarray(slots, jnp.int32))


def assemble_blocks(A, element_patches, P: Pattern, k):
    """The element matrices A (ne, 3k, 3k) summed into the rows (n_patches, k, m k) of the
    assembled matrix: row (p, i), column (slot, j) of the :class:`Pattern`."""
    ne = A.shape[0]
    blocks = A.reshape(ne, 3, k, 3, k).transpose(0, 1, 3, 2, 4)  # (ne, a, b, k, k)
    rows = jnp.broadcast_to(element_patches[:, :, None], (ne, 3, 3))
    n, m = P.neighbors.shape
    B = jnp.zeros((n, m, k, k), A.dtype).at[rows, P.slots].add(blocks)
    return B.transpose(0, 2, 1, 3).reshape(n, k, m * k)  # the layout of the product's dot


def apply_blocks(B, neighbors, v):
    """The product of the assembled rows B (:func:`assemble_blocks`) with v (n_patches, k):
    one gather, no scatter (cheaper than the element-by-element product: benchmarks/solid_solve.py)."""
    v_pad = jnp.concatenate([v, jnp.zeros((1,) + v.shape[1:], v.dtype)])
    return jnp.einsum("pic,pc->pi", B, v_pad[neighbors].reshape(B.shape[0], -1))


def assemble(A, element_patches, n_patches, k, diagonal=None):
    """The dense matrix (n_patches k, n_patches k) of :func:`apply_elements` (plus a
    ``diagonal`` (n_patches, k)), for systems small enough to factor."""
    ne = A.shape[0]
    dofs = (element_patches[:, :, None] * k + jnp.arange(k)).reshape(ne, 3 * k)
    D = jnp.zeros((n_patches * k, n_patches * k), A.dtype).at[dofs[:, :, None], dofs[:, None, :]].add(A)
    return D if diagonal is None else D + jnp.diag(diagonal.reshape(-1))


def patch_blocks(A, element_patches, n_patches, k):
    """The diagonal blocks (n_patches, k, k) of the operator of :func:`apply_elements`:
    each patch's own k x k coupling (Jacobi by patch)."""
    ne = A.shape[0]
    blocks = A.reshape(ne, 3, k, 3, k)[:, jnp.arange(3), :, jnp.arange(3), :]  # (3, ne, k, k)
    blocks = jnp.swapaxes(blocks, 0, 1)
    return jnp.zeros((n_patches, k, k), A.dtype).at[element_patches].add(blocks)


def stress(model, material, P: Points, u):
    """Cauchy stress (n, 2, 2) [Pa] at the points (plane strain keeps sigma_zz aside)."""
    lam, mu = model.plane.lame(material)
    _, H = _local(model, P, u)
    e = model.kinematics.strain(H)
    tr = e[:, 0, 0] + e[:, 1, 1]
    eye = jnp.eye(2, dtype=e.dtype)
    S = lam[P.material][:, None, None] * tr[:, None, None] * eye + 2 * mu[P.material][:, None, None] * e
    return model.kinematics.cauchy(S, H)
