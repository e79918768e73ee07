"""A two-level preconditioner: patch blocks plus a coarse space of aggregate modes.

Block Jacobi alone leaves the smooth, low-energy modes (bending of a slender body) to CG,
which then needs hundreds of iterations. The coarse space groups the physical patches into
aggregates (boxes of the mesh) and gives each aggregate its three rigid modes, and for
linear covers the near-null modes of their linear dependence (the gradient DOFs constant,
and linear, over the aggregate); the coarse matrix A_c = P^T A P is assembled from the
element matrices (dense: at most ~1200 coarse DOFs) and inverted once per system. The
preconditioner is additive, z = B^-1 r + P A_c^-1 P^T r, symmetric positive definite, so
PCG stays PCG.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import elastic
from .cover import Cover


class Aggregates(eqx.Module):
    """group (n_patches,): the aggregate of each patch; modes (n_patches, k, m): the
    aggregate's rigid modes (x, y translation, rotation about its centroid) at the patch's
    DOFs, and for linear covers four constant-gradient and eight linear-gradient modes
    (m = 15); n_groups: static."""

    group: jax.Array
    modes: jax.Array
    n_groups: int = eqx.field(static=True)


def n_modes(dofs_per_patch: int) -> int:
    """Coarse modes an aggregate: 3 rigid (constant covers); 3 + 4 + 8 (linear covers)."""
    return 3 if dofs_per_patch == 2 else 15


def auto_groups(n_patches: int, dofs_per_patch: int, max_coarse: int = 1200) -> int:
    """One aggregate per 8 patches, at most ``max_coarse`` coarse DOFs: the dense coarse
    product costs (m n_groups)^2 an iteration, the fine product ~ n_patches."""
    return min(max(n_patches // 8, 1), max_coarse // n_modes(dofs_per_patch))


def aggregates(cover: Cover, dofs_per_patch: int, n_target: int, spare_patches: int = 0) -> Aggregates:
    """About ``n_target`` aggregates: the patches' nodes binned in square boxes (host)."""
    x = cover.mesh.nodes[cover.patch_node]
    lo, hi = x.min(axis=0), x.max(axis=0)
    side = max(float(np.sqrt(np.prod(np.maximum(hi - lo, 1e-12)) / max(n_target, 1))), 1e-12)
    cell = np.floor((x - lo) / side).astype(np.int64)
    _, group = np.unique(cell[:, 0] * (cell[:, 1].max() + 1) + cell[:, 1], return_inverse=True)
    n_groups = int(group.max()) + 1
    centre = np.stack([np.bincount(group, x[:, d]) for d in range(2)], 1) / np.bincount(group)[:, None]
    rel = x - centre[group]
    modes = np.zeros((cover.n_patches, dofs_per_patch, n_modes(dofs_per_patch)))
    modes[:, :, :3] = elastic.rigid_modes(rel, dofs_per_patch)  # about the aggregate's centre
    if dofs_per_patch == 6:
        # A constant over the aggregate, d = 0: the local form of the linear
        # dependence of linear covers (near-null modes that stall CG otherwise).
        # One aggregate goes without them: their sum over all aggregates (A = B
        # everywhere, d = 0) is the global linear dependence, a null mode of A_c.
        for j in range(4):
            modes[group > 0, 2 + j, 3 + j] = 1.0
        # A linear over the aggregate, d = 0: the field sum_i w_i A_i (x - x_i) is then
        # the interpolation error of a quadratic, O(h^2), so these modes too are
        # near-null; without them the two-level condition number is ~1e4, with them ~30.
        for j in range(4):
            for axis in range(2):
                modes[:, 2 + j, 7 + 2 * j + axis] = rel[:, axis]
    group = np.concatenate([group, np.zeros(spare_patches, np.int64)])
    modes = np.concatenate([modes, np.zeros((spare_patches, dofs_per_patch, modes.shape[2]))])
    dtype = jnp.result_type(float)
    return Aggregates(jnp.asarray(group, jnp.int32), jnp.asarray(modes, dtype), n_groups)


class CoarseSpace(eqx.Module):
    """The constrained prolongation (n_patches, k, m), the groups, and the inverse of
    A_c + delta I (m n_groups, m n_groups), delta = 1e-10 max diag(A_c), from its Cholesky
    factor (applied as a dense product: XLA's triangular solves are slow on CPU). The shift
    only matters on empty rows (aggregates without a free DOF, where P^T r is zero)."""

    P: jax.Array
    group: jax.Array
    inverse: jax.Array


def coarse_space(agg: Aggregates, A, elements, free, diagonal=None) -> CoarseSpace:
    """A_c = P^T A P from the element matrices A (ne, 3k, 3k) (plus a diagonal part
    (n_patches, k), a lumped mass) on the free DOFs, factorised."""
    k = free.shape[1]
    m = agg.modes.shape[2]
    P = jax.lax.stop_gradient(agg.modes * free[:, :, None])
    A = jax.lax.stop_gradient(A)
    ne = elements.shape[0]
    Pe = P[elements]  # (ne, 3, k, m)
    local = jnp.einsum("eakm,eakbl,ebln->eambn", Pe, A.reshape(ne, 3, k, 3, k), Pe)
    g = agg.group[elements]  # (ne, 3)
    modes = jnp.arange(m)
    rows = (m * g[:, :, None] + modes).reshape(ne, 3, m, 1, 1)
    cols = (m * g[:, :, None] + modes).reshape(ne, 1, 1, 3, m)
    nc = m * agg.n_groups
    Ac = jnp.zeros((nc, nc), A.dtype).at[
        jnp.broadcast_to(rows, local.shape), jnp.broadcast_to(cols, local.shape)].add(local)
    if diagonal is not None:
        own = jnp.einsum("pkm,pk,pkn->pmn", P, jax.lax.stop_gradient(diagonal), P)
        idx = m * agg.group[:, None] + modes
        Ac = Ac.at[idx[:, :, None], idx[:, None, :]].add(own)
    shift = 1e-10 * jnp.max(jnp.diagonal(Ac))
    Ac = 0.5 * (Ac + Ac.T) + shift * jnp.eye(nc, dtype=Ac.dtype)
    factor = jnp.linalg.cholesky(Ac)
    return CoarseSpace(P, agg.group, jax.scipy.linalg.cho_solve((factor, True), jnp.eye(nc, dtype=Ac.dtype)))


def correction(C: CoarseSpace, r):
    """P A_c^-1 P^T r (n_patches, k)."""
    m = C.P.shape[2]
    n_groups = C.inverse.shape[0] // m
    rc = jax.ops.segment_sum(jnp.einsum("pkm,pk->pm", C.P, r), C.group, n_groups).reshape(-1)
    y = (C.inverse @ rc).reshape(n_groups, m)
    return jnp.einsum("pkm,pm->pk", C.P, y[C.group])
