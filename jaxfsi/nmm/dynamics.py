"""Implicit NMM dynamics and statics on masked DOFs, solved by matrix-free PCG.

Newmark's family (beta, gamma): average acceleration (1/4, 1/2) conserves the energy of a
linear system; Shi's DDA scheme (1/2, 1) is the classic NMM/DDA integrator, numerically
dissipative, and with ``velocity_factor`` = 0 (velocities reset each step) it marches to
the static solution. Each step solves (M / (beta dt^2) + K_T) du = -R by Newton with a
fixed, static number of iterations (one is exact for linear elasticity), CG warm-started
from the Newmark predictor. Constrained DOFs (``free`` = 0) stay at their value.
"""

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import cg, elastic
from . import coarse as coarse_mod


@dataclasses.dataclass(frozen=True)
class Newmark:
    """Newmark's scheme; ``velocity_factor`` scales the velocity carried to the next
    step (1: dynamics; 0: Shi's static mode)."""

    beta: float = 0.25
    gamma: float = 0.5
    velocity_factor: float = 1.0

    def __post_init__(self):
        if not (0 < self.beta <= 0.5 and 0.5 <= self.gamma <= 1.0):
            raise ValueError(f"Newmark needs 0 < beta <= 1/2 and 1/2 <= gamma <= 1, got "
                             f"{self.beta}, {self.gamma}")
        if not 0 <= self.velocity_factor <= 1:
            raise ValueError(f"velocity_factor must be in [0, 1], got {self.velocity_factor}")


AVERAGE_ACCELERATION = Newmark(0.25, 0.5)
SHI_DDA = Newmark(0.5, 1.0)


@dataclasses.dataclass(frozen=True)
class SolverOptions:
    """Newton iterations per step (static) and the CG tolerances; ``rtol`` None means
    1e-10 in float64 and 1e-5 in float32 (where 1e-10 is below round-off)."""

    newton_iterations: int = 1
    rtol: float | None = None
    atol: float = 0.0
    max_iter: int = 20000

    def __post_init__(self):
        if self.rtol is None:
            default = 1e-10 if jnp.result_type(float) == jnp.float64 else 1e-5
            object.__setattr__(self, "rtol", default)
        if not (self.rtol > 0 and self.atol >= 0 and self.max_iter > 0 and self.newton_iterations > 0):
            raise ValueError(f"invalid solver options {self}")


class SolidState(NamedTuple):
    """Patch DOFs (n_patches, k): displacement u [m], velocity v [m/s], acceleration a
    [m/s^2]."""

    u: jax.Array
    v: jax.Array
    a: jax.Array


class StepInfo(NamedTuple):
    """The worst CG solve of a step: iterations, relative residual, all converged; and the
    Newton residual norm after the last iteration [N/m]."""

    cg_iterations: jax.Array
    cg_residual: jax.Array
    converged: jax.Array
    newton_residual: jax.Array


def _merge(a: cg.SolveInfo, b: cg.SolveInfo | None):
    if b is None:
        return a
    return cg.SolveInfo(jnp.maximum(a.iterations, b.iterations), jnp.maximum(a.residual, b.residual),
                        a.converged & b.converged)


class System(NamedTuple):
    """The Newton matrix K_T + mass_coef M as element matrices A (ne, 3k, 3k), the inverse
    of its patch blocks (constrained rows made identity) and, optionally, the coarse space
    of the two-level preconditioner (:mod:`.coarse`)."""

    A: jax.Array
    inverse_blocks: jax.Array
    coarse: coarse_mod.CoarseSpace | None


def system(model, material, Q, elements, free, u, mass_coef, lumped=None, aggregates=None) -> System:
    """Build the :class:`System` at u (for linear elasticity it does not depend on u, so a
    run builds it once); with ``aggregates``, the coarse space too."""
    n_patches, k = u.shape
    consistent = mass_coef if lumped is None else 0.0
    A = elastic.element_matrices(model, material, Q, u, elements.shape[0], 1.0, consistent)
    blocks = elastic.patch_blocks(A, elements, n_patches, k)
    if lumped is not None:
        blocks = blocks + mass_coef * jax.vmap(jnp.diag)(lumped)
    pair = free[:, :, None] * free[:, None, :]
    blocks = pair * blocks + jax.vmap(jnp.diag)(1 - free)
    coarse = None
    if aggregates is not None:
        diagonal = None if lumped is None else mass_coef * lumped
        coarse = coarse_mod.coarse_space(aggregates, A, elements, free, diagonal)
    return System(A, jnp.linalg.inv(jax.lax.stop_gradient(blocks)), coarse)


def _newton(model, material, Q, elements, free, u, residual, mass_coef, lumped, options: SolverOptions,
            force_scale, prebuilt: System | None = None, aggregates=None):
    """Newton on the free DOFs for residual(u) = 0 with Jacobian K_T(u) + mass_coef M,
    applied element by element. Each correction is solved to rtol times the larger of its
    right-hand side and ``force_scale`` [N/m] (the forces in play), so a good predictor is
    not polished to a relative 1e-10 of its own tiny residual."""
    info = None
    for _ in range(options.newton_iterations):
        S = prebuilt if prebuilt is not None else system(model, material, Q, elements, free, u,
                                                         mass_coef, lumped, aggregates)

        def matvec(w, A=S.A):
            w = free * w
            out = elastic.apply_elements(A, elements, w)
            if lumped is not None:
                out = out + mass_coef * lumped * w
            return free * out + (1 - free) * w

        def precondition(r, S=S):
            z = jnp.einsum("nij,nj->ni", S.inverse_blocks, r)
            if S.coarse is not None:
                z = z + free * coarse_mod.correction(S.coarse, free * r)
            return z

        du, solve_info = cg.solve(matvec, -free * residual(u), precondition, rtol=options.rtol,
                                  atol=options.atol + options.rtol * force_scale, max_iter=options.max_iter)
        u = u + free * du
        info = _merge(solve_info, info)
    return u, info, jnp.sqrt(jnp.sum((free * residual(u)) ** 2))


def _norm(x):
    return jnp.sqrt(jnp.sum(x * x))


def static_solve(model, material, Q, elements, free, f_ext, u0, options: SolverOptions, aggregates=None):
    """u with f_int(u) = f_ext on the free DOFs. Returns ``(u, StepInfo)``."""
    def residual(u):
        return elastic.internal_force(model, material, Q, u) - f_ext

    u, info, res = _newton(model, material, Q, elements, free, u0, residual, 0.0, None, options,
                           _norm(free * f_ext), aggregates=aggregates)
    return u, StepInfo(info.iterations, info.residual, info.converged, res)


def newmark_step(model, scheme: Newmark, material, Q, elements, free, f_ext, state: SolidState, dt,
                 options: SolverOptions, lumped=None, prebuilt: System | None = None, aggregates=None):
    """One implicit step: M a1 + f_int(u1) = f_ext with Newmark's relations. Returns
    ``(state, StepInfo)``. ``prebuilt``: the step's :class:`System` when it is constant
    (linear elasticity, fixed dt)."""
    beta, gamma = scheme.beta, scheme.gamma
    v0 = scheme.velocity_factor * state.v
    a0 = scheme.velocity_factor * state.a
    pred = state.u + dt * v0 + dt * dt * (0.5 - beta) * a0
    c = 1.0 / (beta * dt * dt)

    def accel(u1):
        return c * (u1 - pred)

    def residual(u1):
        return (elastic.mass_times(model, material, Q, accel(u1), lumped)
                + elastic.internal_force(model, material, Q, u1) - f_ext)

    guess = pred + beta * dt * dt * a0
    f_int = elastic.internal_force(model, material, Q, state.u)
    scale = (_norm(free * f_ext) + _norm(free * f_int)
             + _norm(free * elastic.mass_times(model, material, Q, a0, lumped)))
    u1, info, res = _newton(model, material, Q, elements, free, free * guess + (1 - free) * state.u,
                            residual, c, lumped, options, scale, prebuilt, aggregates)
    a1 = free * accel(u1)
    v1 = free * (v0 + dt * ((1 - gamma) * a0 + gamma * a1))
    return SolidState(u1, v1, a1), StepInfo(info.iterations, info.residual, info.converged, res)


def energy(model, material, Q, state: SolidState, f_ext, lumped=None):
    """Total mechanical energy T + Pi_int - f_ext . u [J/m] (constant external loads)."""
    return (elastic.kinetic_energy(model, material, Q, state.v, lumped)
            + elastic.strain_energy(model, material, Q, state.u) - jnp.sum(f_ext * state.u))
