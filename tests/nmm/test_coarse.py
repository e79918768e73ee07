"""The two-level preconditioner (:mod:`jaxfsi.nmm.coarse`): linear covers' coarse space needs
its linear gradient modes."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxfsi.nmm import dynamics
from jaxfsi.scenes.cantilever import cantilever


def _two_level_condition_number(scene):
    """kappa of the two-level preconditioned stiffness on the free DOFs (dense, small)."""
    solid = scene.solid
    S = dynamics.system(solid.discretisation, scene.params, solid.u0, dynamics.Inertia())
    matvec, precondition = dynamics.operator(S, solid.discretisation)
    n, k = scene.solid.u0.shape
    free = np.asarray(scene.solid.free).reshape(-1) > 0

    def dense(fn):
        columns = jax.vmap(lambda e: fn(e.reshape(n, k)).reshape(-1))(jnp.eye(n * k))
        return np.asarray(columns)[np.ix_(free, free)]

    A, B = dense(matvec), dense(precondition)
    w, V = np.linalg.eigh(0.5 * (B + B.T))
    assert w.min() > 0  # the preconditioner is SPD on the free DOFs
    L = V * np.sqrt(w)
    ev = np.linalg.eigvalsh(L.T @ A @ L)
    return ev[-1] / ev[0]


def test_linear_cover_coarse_space_needs_its_linear_gradient_modes():
    # A_i linear over an aggregate with d_i = 0 gives the field sum_i w_i A_i (x - x_i), the
    # interpolation error of a quadratic: near-null. The coarse space carries these modes.
    scene = cantilever(mesh_size=0.05, order=1)
    full = _two_level_condition_number(scene)
    agg = scene.solid.aggregates
    without = eqx.tree_at(lambda s: s.solid.aggregates, scene,
                          eqx.tree_at(lambda a: a.modes, agg, agg.modes[:, :, :7]))
    assert full < 100 and _two_level_condition_number(without) > 1e3
