"""Implicit NMM dynamics and statics on masked DOFs, solved by matrix-free PCG.

Newmark's family (beta, gamma): average acceleration (1/4, 1/2) conserves the energy of a
linear system (with damping C = a M, ``SolidModel.damping``, it loses exactly
du . C (v0 + v1) / 2 a step); Shi's DDA scheme (1/2, 1) is the classic NMM/DDA integrator, numerically
dissipative, and with ``velocity_factor`` = 0 (velocities reset each step) it marches to
the static solution. Each step solves (M / (beta dt^2) + K_T) du = -R by Newton with a
fixed, static number of iterations (one is exact for linear elasticity), CG warm-started
from the Newmark predictor. Constrained DOFs (``free`` = 0) stay at their value.
"""

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jaxtyping import Scalar, ScalarLike

from . import cg, elastic, recycle
from . import coarse as coarse_mod
from .discretisation import Discretisation, ElementMatrices, PatchField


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


def dissipative(gamma=0.6) -> Newmark:
    """Newmark with beta = (gamma + 1/2)^2 / 4: unconditionally stable, damping the modes
    a step resolves poorly (damping ratio ~ (gamma - 1/2) omega dt / 2 for omega dt << 1,
    so slow modes keep their amplitude). A solid under a fluid's load that lags a step
    (the staggered coupling) needs it: average acceleration is neutral, and the lag
    feeds its highest modes (measured on the hydrostatic plate)."""
    return Newmark(0.25 * (gamma + 0.5) ** 2, gamma)


@dataclasses.dataclass(frozen=True)
class SolverOptions:
    """Newton iterations per step (static) and the CG tolerances; ``rtol`` None means
    1e-10 in float64 and 1e-5 in float32 (where 1e-10 is below round-off); ``recycle``:
    past corrections a linear dynamic run projects each step's guess on (0: none);
    ``dense_max_dofs``: a dynamic step's system with at most this many DOFs is factorised
    (dense Cholesky), and the factor is CG's preconditioner, so that CG meets the
    tolerance in an iteration or two, forward and in the adjoint (no recycled basis
    there: :meth:`recycles`): a linear run
    factorises once and keeps the inverse (one product a step), St. Venant-Kirchhoff
    every Newton iteration (0: never; static solves always use the matrix-free PCG)."""

    newton_iterations: int = 1
    rtol: float | None = None
    atol: float = 0.0
    max_iter: int = 20000
    recycle: int = 8
    dense_max_dofs: int = 2500

    def __post_init__(self):
        if self.rtol is None:
            default = 1e-10 if jnp.result_type(float) == jnp.float64 else 1e-5
            object.__setattr__(self, "rtol", default)
        if not (self.rtol > 0 and self.atol >= 0 and self.max_iter > 0 and self.newton_iterations > 0
                and self.recycle >= 0 and self.dense_max_dofs >= 0):
            raise ValueError(f"invalid solver options {self}")

    def recycles(self, n_dof):
        """Whether a linear run of ``n_dof`` DOFs keeps past corrections (an iterative solve)."""
        return self.recycle > 0 and not _factorised(n_dof, self.dense_max_dofs)


def _factorised(n_dof, dense_max_dofs):
    """Whether a dynamic step's system of ``n_dof`` DOFs is factorised (dense Cholesky)."""
    return 0 < n_dof <= dense_max_dofs


class Motion(NamedTuple):
    """Patch DOFs (n_patches, k): displacement u [m], velocity v [m/s], acceleration a
    [m/s^2]; ``basis``: past step corrections for the next solve's guess (:mod:`.recycle`;
    None: every solve starts from the predictor)."""

    u: PatchField
    v: PatchField
    a: PatchField
    basis: recycle.Basis | None = None


class StepInfo(NamedTuple):
    """The worst CG solve of a step: iterations, residual ||b - A x|| relative to the
    larger of ||b|| and the forces in play (what the tolerance is relative to), all
    converged; and the Newton residual norm after the last iteration [N/m]."""

    cg_iterations: jax.Array
    cg_residual: jax.Array
    converged: jax.Array
    newton_residual: jax.Array


class ExtraForce(NamedTuple):
    """A nonsmooth force a step adds to its residual (crack faces' contact,
    :mod:`.contact`): ``force(u)`` (n_patches, k) [N/m], ``tangent(u)`` its symmetric
    stiffness at u as ``(w -> K w, patch-diagonal blocks (n_patches, k, k))`` (the block
    preconditioner takes the blocks in), and the Newton ``iterations`` it needs (at least;
    its active set changes between them)."""

    force: Callable
    tangent: Callable
    iterations: int


def _merge(a: cg.SolveInfo, b: cg.SolveInfo | None):
    if b is None:
        return a
    return cg.SolveInfo(jnp.maximum(a.iterations, b.iterations), jnp.maximum(a.residual, b.residual),
                        a.converged & b.converged)


class System(NamedTuple):
    """The Newton matrix K_T + mass_coef M + damping_coef C as element matrices A (ne, 3k,
    3k) plus a diagonal part (lumped mass and damping, or None), the inverse of its patch
    blocks (constrained rows made identity) and, optionally, the coarse space of the
    two-level preconditioner (:mod:`.coarse`). A linear system also keeps its parts, the
    element stiffness K, consistent mass M and damping C (None when lumped or undamped),
    so that a step's forces and energies are element-matrix products instead of
    quadrature sums. A small one, optionally, the dense Cholesky factor (n_dof, n_dof,
    lower) of its matrix on the free DOFs (constrained rows identity) and, kept with its
    parts, the inverse; with a pattern, its assembled block rows
    (``elastic.assemble_blocks``) for the products; ``patch_blocks`` the patch-diagonal
    blocks before inversion (a further stiffness's are added to them: contact)."""

    A: jax.Array
    diagonal: jax.Array | None
    inverse_blocks: jax.Array
    coarse: coarse_mod.CoarseSpace | None
    K: jax.Array | None = None
    M: jax.Array | None = None
    C: jax.Array | None = None
    inverse: jax.Array | None = None
    blocks: jax.Array | None = None
    neighbors: jax.Array | None = None
    factor: jax.Array | None = None
    patch_blocks: jax.Array | None = None


class Inertia(NamedTuple):
    """The Newton matrix's terms beside the stiffness: ``mass_coef`` (M + M_a) +
    ``damping_coef`` (C + Z), M the consistent mass or, given, the ``lumped`` one
    (n_patches, k) [kg/m], C = damping M where the model is damped, ``added`` the element
    matrices of an added mass M_a and ``impedance`` those of an added damping Z (a
    fluid's, :mod:`jaxfsi.coupling`)."""

    mass_coef: ScalarLike = 0.0
    damping_coef: ScalarLike = 0.0
    lumped: PatchField | None = None
    added: ElementMatrices | None = None
    impedance: ElementMatrices | None = None


def _lumped_damping(D: Discretisation, material, lumped):
    """The lumped damping C = damping M (n_patches, k) [kg/(m s)] beside a lumped mass, or
    None (consistent mass, or no damping)."""
    if lumped is None or not D.model.damping:
        return None
    return elastic.lumped_mass(D.model, material.damping_material(), D.quadrature, lumped.shape[0])


def system(D: Discretisation, material: elastic.Material, u: PatchField, inertia: Inertia, *,
           stiffness_coef: ScalarLike = 1.0, keep_parts: bool = False, dense_max_dofs: int = 0,
           invert: bool = True) -> System:
    """Build the :class:`System` of stiffness_coef K_T(u) plus the ``inertia`` terms at u
    (for linear elasticity it does not depend on u, so a run builds it once,
    ``keep_parts``; M_a and Z are kept out of the parts); with the discretisation's
    aggregates, the coarse space too; with at most ``dense_max_dofs`` DOFs, its dense
    Cholesky factor (and, with ``keep_parts`` and ``invert``, the inverse: a product a
    step for a system built once a run, not where a crack rebuilds it) instead of the
    coarse space."""
    model, Q, elements, free = D.model, D.quadrature, D.elements, D.free
    mass_coef, damping_coef, lumped, added, impedance = inertia
    n_patches, k = u.shape
    ne = elements.shape[0]
    K = M = C = None
    consistent = lumped is None
    if consistent and model.damping:
        C = elastic.element_matrices(model, material.damping_material(), Q, u, ne, 0.0, 1.0)
    if keep_parts:
        K = elastic.element_matrices(model, material, Q, u, ne, stiffness_coef, 0.0)
        M = elastic.element_matrices(model, material, Q, u, ne, 0.0, 1.0) if consistent else None
        A = K if M is None else K + mass_coef * M
    else:
        A = elastic.element_matrices(model, material, Q, u, ne, stiffness_coef,
                                     mass_coef if consistent else 0.0)
    if C is not None:
        A = A + damping_coef * C
    if added is not None:
        A = A + mass_coef * added
    if impedance is not None:
        A = A + damping_coef * impedance
    diagonal = None if consistent else mass_coef * lumped
    lumped_c = _lumped_damping(D, material, lumped)
    if lumped_c is not None:
        diagonal = diagonal + damping_coef * lumped_c
    blocks = elastic.patch_blocks(A, elements, n_patches, k)
    if diagonal is not None:
        blocks = blocks + jax.vmap(jnp.diag)(diagonal)
    pair = free[:, :, None] * free[:, None, :]
    blocks = pair * blocks + jax.vmap(jnp.diag)(1 - free)
    coarse = inverse = factor = None
    if _factorised(n_patches * k, dense_max_dofs):
        factor = _dense_factor(jax.lax.stop_gradient(elastic.assemble(A, elements, n_patches, k, diagonal)),
                               free.reshape(-1))
        if keep_parts and invert:  # built once a run: a product a step instead of two triangular solves
            inverse = jax.scipy.linalg.cho_solve((factor, True), jnp.eye(factor.shape[0], dtype=factor.dtype))
    elif D.aggregates is not None:
        coarse = coarse_mod.coarse_space(D.aggregates, A, elements, free, diagonal)
    rows = None if D.pattern is None else elastic.assemble_blocks(A, elements, D.pattern, k)
    blocks = jax.lax.stop_gradient(blocks)
    return System(A, diagonal, jnp.linalg.inv(blocks), coarse, K, M, C if keep_parts else None, inverse, rows,
                  None if D.pattern is None else D.pattern.neighbors, factor, blocks)


def _dense_factor(D, free):
    """The lower Cholesky factor of free D free + (1 - free) I (SPD)."""
    D = free[:, None] * D * free[None, :] + jnp.diag(1 - free)
    return jax.scipy.linalg.cho_factor(D, lower=True)[0]


def _dense_solve(S: System, r):
    """The dense system's answer to r (n_patches, k): its inverse's product, or two
    triangular solves with its factor."""
    flat = r.reshape(-1)
    if S.inverse is not None:
        return (S.inverse @ flat).reshape(r.shape)
    return jax.scipy.linalg.cho_solve((S.factor, True), flat).reshape(r.shape)


def operator(S: System, D: Discretisation):
    """``(matvec, precondition)`` of the system on the free DOFs, for :func:`cg.solve`:
    w -> free A (free w) + (1 - free) w (identity on the constrained DOFs, so SPD and
    consistent for any right-hand side, the cotangents of reverse mode included), and the
    preconditioner: the dense system's exact solve where it has one, else two-level
    (patch blocks plus the coarse correction)."""
    elements, free = D.elements, D.free

    def matvec(w):
        v = free * w
        if S.blocks is not None:
            out = elastic.apply_blocks(S.blocks, S.neighbors, v)
        else:
            out = elastic.apply_elements(S.A, elements, v)
        if S.diagonal is not None:
            out = out + S.diagonal * v
        return free * out + (1 - free) * w

    def precondition(r):
        if S.factor is not None:
            return _dense_solve(S, r)
        z = jnp.einsum("nij,nj->ni", S.inverse_blocks, r)
        if S.coarse is not None:
            z = z + free * coarse_mod.correction(S.coarse, free * r)
        return z

    return matvec, precondition


def forces(D: Discretisation, material: elastic.Material, lumped: PatchField | None = None,
           S: System | None = None) -> tuple[Callable, Callable, Callable | None]:
    """The triple (u -> f_int(u), v -> M v, v -> C v or None undamped) [N/m]:
    element-matrix products for a linear :class:`System` with its parts, otherwise
    quadrature sums (autodiff of the energies)."""
    model, Q, elements = D.model, D.quadrature, D.elements
    parts = S is not None and S.K is not None
    if parts:
        def f_int(u):
            return elastic.apply_elements(S.K, elements, u)

        def m_times(v):
            return lumped * v if S.M is None else elastic.apply_elements(S.M, elements, v)
    else:
        def f_int(u):
            return elastic.internal_force(model, material, Q, u)

        def m_times(v):
            return elastic.mass_times(model, material, Q, v, lumped)
    c_times = None
    if model.damping:
        lumped_c = _lumped_damping(D, material, lumped)

        def c_times(v):
            if parts and S.C is not None:
                return elastic.apply_elements(S.C, elements, v)
            return elastic.mass_times(model, material.damping_material(), Q, v, lumped_c)
    return f_int, m_times, c_times


def _newton(D: Discretisation, material, u, residual, inertia: Inertia, options: SolverOptions, force_scale,
            *,
            prebuilt: System | None = None, basis: recycle.Basis | None = None, dense_max_dofs=0,
            extra: ExtraForce | None = None, first_residual=None):
    """Newton on the free DOFs for residual(u) = 0 with Jacobian K_T(u) plus the
    ``inertia`` terms, applied element by element. Each correction is solved to rtol
    times the larger of its right-hand side and ``force_scale`` [N/m] (the forces in
    play), so a good predictor is not polished to a relative 1e-10 of its own tiny
    residual. With ``basis`` (a constant ``prebuilt`` system only) the first correction
    starts from its projection onto the past corrections (:mod:`.recycle`) and joins
    them. A system built here with at most ``dense_max_dofs`` DOFs is factorised
    (:func:`system`). Returns ``(u, info, residual norm, basis)``. ``extra``: a nonsmooth
    force already in ``residual``, its tangent added to the matrix's at each iterate (and
    as many iterations as it needs); ``first_residual``: the residual at ``u`` where the
    caller has it (None: evaluated here)."""
    free = D.free
    iterations = options.newton_iterations if extra is None else max(options.newton_iterations,
                                                                       extra.iterations)

    def iterate(u, basis, first):
        S = prebuilt if prebuilt is not None else system(D, material, u, inertia,
                                                         dense_max_dofs=dense_max_dofs)
        if extra is not None:
            tangent, extra_blocks = extra.tangent(u)
        if extra is not None and S.factor is None:  # the block preconditioner with its blocks
            pair = free[:, :, None] * free[:, None, :]
            more = jax.lax.stop_gradient(pair * extra_blocks)
            S = S._replace(inverse_blocks=jnp.linalg.inv(S.patch_blocks + more))
        matvec, precondition = operator(S, D)
        if extra is not None:
            matvec = _with_tangent(matvec, tangent, free)
        b = -free * (residual(u) if first_residual is None or not first else first_residual)
        # The tolerance is set by b, not by what a guess leaves of it: the same accuracy
        # with or without the basis; a b already within it gets no correction.
        reference = jnp.maximum(force_scale, _norm(b))
        atol = options.atol + options.rtol * reference
        # an exact (dense) preconditioner makes CG's first iteration the direct solve
        recycled = basis is not None and first and S.factor is None
        x0 = jnp.zeros_like(b)
        if recycled:  # the guess carries no gradient; the true residual b - A x0 carries A's
            x0 = jnp.where(_norm(b) > atol, jax.lax.stop_gradient(recycle.project(basis, b)), x0)
        rhs = b - matvec(x0) if recycled else b
        du, solve_info = cg.solve(matvec, rhs, precondition, rtol=options.rtol, atol=atol,
                                  max_iter=options.max_iter)
        du = x0 + du
        if recycled:  # A du = b to the CG tolerance: the image without a product
            basis = recycle.extend(basis, jax.lax.stop_gradient(du), jax.lax.stop_gradient(b))
        # ||b - A du|| [N/m] and relative to the stopping test's reference (<= rtol: met)
        left = solve_info.residual * _norm(rhs)
        solve_info = solve_info._replace(residual=left / jnp.maximum(reference, jnp.finfo(b.dtype).tiny))
        return u + free * du, solve_info, basis, left

    u, info, basis, left = iterate(u, basis, True)
    if iterations > 1:  # the rest in a loop: one traced iteration, whatever their number
        def more(carry, _):
            u, info = carry
            u, solve_info, _, _ = iterate(u, None, False)
            return (u, _merge(solve_info, info)), None

        (u, info), _ = jax.lax.scan(more, (u, info), None, length=iterations - 1)
    if prebuilt is None or extra is not None or iterations > 1:
        left = _norm(free * residual(u))
    # else the residual is affine in u with the prebuilt matrix its Jacobian: what the solve left
    return u, info, left, basis


def _with_tangent(matvec, tangent, free):
    """The matvec plus free K free of a further tangent K (w -> K w)."""
    return lambda w: matvec(w) + free * tangent(free * w)


def _norm(x):
    """||x|| for tolerances and diagnostics only: no gradient (sqrt's is infinite at 0,
    and a zero cotangent times it would poison reverse mode with NaN)."""
    x = jax.lax.stop_gradient(x)
    return jnp.sqrt(jnp.sum(x * x))


def static_solve(D: Discretisation, material: elastic.Material, f_ext: PatchField, u0: PatchField,
                 options: SolverOptions) -> tuple[PatchField, StepInfo]:
    """u with f_int(u) = f_ext on the free DOFs. Returns ``(u, StepInfo)``."""
    def residual(u):
        return elastic.internal_force(D.model, material, D.quadrature, u) - f_ext

    u, info, res, _ = _newton(D, material, u0, residual, Inertia(), options, _norm(D.free * f_ext))
    return u, StepInfo(info.iterations, info.residual, info.converged, res)


def newmark_step(D: Discretisation, scheme: Newmark, material: elastic.Material, f_ext: PatchField,
                 state: Motion, dt: ScalarLike, options: SolverOptions, lumped: PatchField | None = None,
                 prebuilt: System | None = None, added: ElementMatrices | None = None,
                 extra: ExtraForce | None = None, impedance: ElementMatrices | None = None,
                 ) -> tuple[Motion, StepInfo]:
    """One implicit step: M a1 + C v1 + f_int(u1) = f_ext with Newmark's relations (C v1
    where the model is damped; M the ``lumped`` mass where given). Returns
    ``(state, StepInfo)``. ``prebuilt``: the step's :class:`System` when it is constant
    (linear elasticity, fixed dt), built with the same ``added``. ``added``: element
    matrices of an added mass M_a for a load f_ext that lags a step behind the solid's
    motion (a partitioned fluid's): M a1 + f_int(u1) = f_ext - M_a (a1 - a0) takes the
    load's change with the acceleration implicitly (the added-mass stabilisation of
    partitioned FSI) and leaves a steady or converged answer unchanged. ``impedance``:
    element matrices of an added damping Z for the part of that load that answers the
    solid's velocity (a compressible fluid's pressure, rho c v_n): f_ext - Z (v1 - v0)
    takes it implicitly (``prebuilt`` built with the same Z). ``extra``: a
    nonsmooth force (:class:`ExtraForce`, crack-face contact) on the left, M a1 + f_int(u1)
    + f_extra(u1) = f_ext (no recycled guess: the matrix changes with its active set)."""
    free, elements = D.free, D.elements
    beta, gamma = scheme.beta, scheme.gamma
    v0 = scheme.velocity_factor * state.v
    a0 = scheme.velocity_factor * state.a
    pred = state.u + dt * v0 + dt * dt * (0.5 - beta) * a0
    c = 1.0 / (beta * dt * dt)

    def accel(u1):
        return c * (u1 - pred)

    def velocity(a1):
        return v0 + dt * ((1 - gamma) * a0 + gamma * a1)

    f_int, m_times, c_times = forces(D, material, lumped, prebuilt)

    def forces_in_play(u1):
        """The residual's terms at u1 but f_ext: inertia, internal force (and damping)."""
        out = [m_times(accel(u1)), f_int(u1)]
        if c_times is not None:
            out.append(c_times(velocity(accel(u1))))
        return out

    def residual(u1, terms=None):
        r = sum(forces_in_play(u1) if terms is None else terms) - f_ext
        if added is not None:
            r = r + elastic.apply_elements(added, elements, accel(u1) - a0)
        if impedance is not None:
            r = r + elastic.apply_elements(impedance, elements, velocity(accel(u1)) - state.v)
        if extra is not None:
            r = r + extra.force(u1)
        return r

    start = free * (pred + beta * dt * dt * a0) + (1 - free) * state.u  # the acceleration a0
    terms = forces_in_play(start)  # once: the scale of the forces in play and the first residual
    scale = _norm(free * f_ext) + sum(_norm(free * t) for t in terms)
    basis = state.basis if prebuilt is not None and extra is None else None
    inertia = Inertia(c, gamma * dt * c, lumped, added, impedance)
    u1, info, res, basis = _newton(D, material, start, residual, inertia, options, scale, prebuilt=prebuilt,
                                   basis=basis, dense_max_dofs=options.dense_max_dofs, extra=extra,
                                   first_residual=residual(start, terms))
    a1 = free * accel(u1)
    v1 = free * velocity(a1)
    basis = state.basis if basis is None else basis
    return Motion(u1, v1, a1, basis), StepInfo(info.iterations, info.residual, info.converged, res)


def energy(D: Discretisation, material: elastic.Material, state: Motion, f_ext: PatchField,
           lumped: PatchField | None = None, S: System | None = None) -> Scalar:
    """Total mechanical energy T + Pi_int - f_ext . u [J/m] (constant external loads); with
    a linear :class:`System` with its parts, from its element matrices."""
    if S is None or S.K is None:
        return (elastic.kinetic_energy(D.model, material, D.quadrature, state.v, lumped)
                + elastic.strain_energy(D.model, material, D.quadrature, state.u) - jnp.sum(f_ext * state.u))
    f_int, m_times, _ = forces(D, material, lumped, S)
    return jnp.sum(0.5 * state.v * m_times(state.v) + (0.5 * f_int(state.u) - f_ext) * state.u)
