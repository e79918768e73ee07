"""Calibration of parameters by gradient descent on a loss of a run's record.

:func:`calibrate` minimises ``loss(params)`` over the named leaves of ``params``, each
optimised as an unconstrained theta: value = exp(theta) for a positive parameter (log
space), or lo (hi / lo)^sigmoid(theta) inside ``bounds``; one compiled value-and-grad
serves every start of the same loss. The default optimiser is BFGS with a backtracking
line search (a handful of parameters, a smooth loss); any optax gradient transformation
can be passed instead. :func:`record_loss` builds the usual loss,
the relative mean-square misfit of a simulated sensor record against a target.
"""

import functools
import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import params as params_mod


class Calibration(NamedTuple):
    """What :func:`calibrate` returns: the parameter ``names``, their ``initial`` and
    ``final`` values (floats, a leaf's first entry), the fitted ``params``, the
    ``history`` (one dict per iteration: ``iteration``, ``loss``, ``values``,
    ``grad_norm`` in theta), the ``iterations`` taken and why it stopped (``reason``)."""

    names: tuple[str, ...]
    initial: dict
    final: dict
    params: object
    history: list
    iterations: int
    reason: str


def sensor_record(scene, n_steps: int, sensor: Callable, *, record_every: int = 1,
                  chunk: int | None = None) -> Callable:
    """``record(params) -> (values, failed)``: ``sensor(final, records)`` of
    :func:`jaxfsi.rollout` over ``n_steps`` steps, and whether the run blew up (a fluid or
    coupled run's non-finite or runaway status, or a neighbour capacity overflow; a solid
    run's non-finite displacement). Pure and jit-able."""
    from .driver import rollout

    def record(params):
        final, records = rollout(scene, params, n_steps, record_every=record_every, chunk=chunk)
        failed = final.status.nonfinite != 0
        if final.fluid is not None:
            failed = failed | (final.fluid.neighbors.error != 0)
        return sensor(final, records), failed

    return record


def record_loss(scene, n_steps: int, sensor: Callable, target, *, record_every: int = 1,
                chunk: int | None = None) -> Callable:
    """``loss(params)``: mean (sensor - target)^2 / mean target^2 of the
    :func:`sensor_record` against ``target`` (the same shape); +inf where the run blew up,
    so that a line search rejects the step and a start that blows up is an error, not a
    huge finite misfit. Pure and jit-able."""
    record = sensor_record(scene, n_steps, sensor, record_every=record_every, chunk=chunk)
    target = jnp.asarray(target)
    scale = jnp.maximum(jnp.mean(target ** 2), jnp.finfo(target.dtype).tiny)

    def loss(params):
        values, failed = record(params)
        return jnp.where(failed, jnp.inf, jnp.mean((values - target) ** 2) / scale)

    return loss


@functools.lru_cache(maxsize=64)
def _transform(bounds, log_space):
    """(theta -> value, value -> theta) of one parameter: value = exp(theta) (log space),
    lo (hi / lo)^sigmoid(theta) (log space, bounded), lo + (hi - lo) sigmoid(theta)
    (bounded) or theta. No start value enters theta -> value, so one compiled iteration
    serves every start."""
    if bounds is None:
        if log_space:
            return jnp.exp, math.log
        return (lambda t: t), (lambda v: v)
    lo, hi = (float(b) for b in bounds)
    if not lo < hi or (log_space and not lo > 0):
        raise ValueError(f"bounds must satisfy {'0 < ' if log_space else ''}lo < hi, got {bounds}")
    a, b = (math.log(lo), math.log(hi)) if log_space else (lo, hi)

    def value(theta):
        v = a + (b - a) * jax.nn.sigmoid(theta)
        return jnp.exp(v) if log_space else v

    def theta(v):
        s = ((math.log(v) if log_space else v) - a) / (b - a)
        return math.log(s / (1 - s))

    return value, theta


@functools.lru_cache(maxsize=16)
def value_and_grad_fn(loss, names, transforms, mode):
    """theta, params -> (loss, d loss / d theta), compiled once per loss, names and mode
    (every start and every line-search trial reuses it). ``mode`` "reverse": one
    value-and-grad (a backward pass over the run, checkpointed as the loss's rollout is);
    "forward": one forward-mode sweep per parameter (``jax.jvp``, the tangents carried
    with the run: no backward pass and no stored states, cheaper for one or two
    parameters)."""
    def objective(theta, params):
        p = params
        for k, n in enumerate(names):
            p = params_mod.replace(p, n, transforms[k](theta[k]))
        return loss(p)

    if mode == "reverse":
        return jax.jit(jax.value_and_grad(objective))

    def value_and_grad(theta, params):
        def sweep(tangent):
            return jax.jvp(lambda t: objective(t, params), (theta,), (tangent,))

        return jax.vmap(sweep, out_axes=(None, 0))(jnp.eye(theta.size, dtype=theta.dtype))

    return jax.jit(value_and_grad)


def _start_and_maps(params, names, start, bounds, log_space):
    """The start values by name (the params' own unless given) and each name's (theta ->
    value, value -> theta) maps, checked: known names, starts inside their bounds."""
    for name in names:
        params_mod.get(params, name)  # unknown names raise here
    start = {n: float(np.asarray(params_mod.get(params, n)).reshape(-1)[0]) for n in names} | (start or {})
    bounds = {n: tuple(float(b) for b in v) for n, v in (bounds or {}).items()}
    logs = {n: log_space if isinstance(log_space, bool) else log_space.get(n, True) for n in names}
    for n in names:
        low, high = bounds.get(n, (0.0 if logs[n] else -math.inf, math.inf))
        if not low < start[n] < high:
            raise ValueError(f"the start of {n}, {start[n]}, must lie in ({low}, {high})")
    return start, {n: _transform(bounds.get(n), logs[n]) for n in names}


def _bfgs_step(evaluate, theta, value, grad, inverse_hessian, max_step):
    """One BFGS iteration: the direction (a steepest-descent step of at most ``max_step``
    in theta before the first curvature pair), an Armijo backtracking line search (a
    sufficient decrease, halving the step), the inverse-Hessian update. Returns ``(step,
    value, grad, inverse Hessian)`` at the new point, or None where the line search finds
    no decrease."""
    if inverse_hessian is None:
        direction = -grad * min(1.0, max_step / max(float(np.max(np.abs(grad))), 1e-300))
    else:
        direction = -inverse_hessian @ grad
    alpha, slope = 1.0, float(grad @ direction)
    for _ in range(30):
        new_value, new_grad = evaluate(theta + alpha * direction)
        if np.isfinite(new_value) and new_value <= value + 1e-4 * alpha * slope:
            break
        alpha *= 0.5
    else:
        return None
    step = alpha * direction
    change = new_grad - grad
    curvature = float(step @ change)
    if curvature > 1e-12 * float(np.linalg.norm(step) * np.linalg.norm(change)):
        if inverse_hessian is None:  # scaled first guess (Nocedal & Wright eq. 6.20)
            inverse_hessian = curvature / float(change @ change) * np.eye(len(theta))
        rho, eye = 1.0 / curvature, np.eye(len(theta))
        left = eye - rho * np.outer(step, change)
        inverse_hessian = left @ inverse_hessian @ left.T + rho * np.outer(step, step)
    return step, new_value, new_grad, inverse_hessian


def calibrate(loss: Callable, params, names: str | Sequence[str], *, start: dict | None = None,
              bounds: dict | None = None, log_space: bool | dict = True, optimizer=None,
              max_iterations: int = 50, loss_tol: float = 1e-12, step_tol: float = 1e-7,
              max_step: float = 0.5, mode: str = "reverse", callback: Callable | None = None) -> Calibration:
    """Fit the leaves ``names`` ("solid.E", "c0"; a solid scene's "E") of ``params`` by
    minimising ``loss(params)``.

    start: initial values by name (default the values in ``params``); bounds: (lo, hi)
    by name; log_space: optimise log(value) (all, or a dict by name; needs positive
    values). ``optimizer``: None for BFGS with an Armijo backtracking line search on the
    host (the first step at most ``max_step`` in theta: a factor e^0.5 in log space), or
    any optax gradient transformation (Adam, ...) applied as it stands. Either way one
    compiled value-and-grad serves every evaluation (compiling a line search into the
    update would compile the run's gradient again inside it). Stops when the loss falls to
    ``loss_tol``, when an iteration moves no theta by more than ``step_tol``, when the line
    search finds no decrease, or after ``max_iterations``. ``mode``: how the gradient is
    taken, "reverse" (value-and-grad) or "forward" (one ``jax.jvp`` sweep a parameter:
    the cheaper for one or two parameters, see :func:`value_and_grad_fn`). ``callback(entry)``
    sees each history entry.
    """
    names = (names,) if isinstance(names, str) else tuple(names)
    if mode not in ("reverse", "forward"):
        raise ValueError(f"mode must be 'reverse' or 'forward', got {mode!r}")
    start, maps = _start_and_maps(params, names, start, bounds, log_space)
    value_and_grad = value_and_grad_fn(loss, names, tuple(maps[n][0] for n in names), mode)

    def evaluate(theta):
        value, grad = value_and_grad(jnp.asarray(theta, jnp.result_type(float)), params)
        return float(value), np.asarray(grad, np.float64)

    def values_of(theta):
        return {n: float(maps[n][0](theta[k])) for k, n in enumerate(names)}

    theta = np.asarray([maps[n][1](start[n]) for n in names], np.float64)
    value, grad = evaluate(theta)
    if optimizer is not None:
        update = jax.jit(optimizer.update)
        state = optimizer.init(jnp.asarray(theta))
    inverse_hessian = None
    history, reason = [], "max_iterations"

    def record(k, theta, value, grad):
        entry = {"iteration": k, "loss": value, "values": values_of(theta),
                 "grad_norm": float(np.linalg.norm(grad))}
        history.append(entry)
        if callback is not None:
            callback(entry)

    for k in range(max_iterations + 1):
        if not (np.isfinite(value) and np.all(np.isfinite(grad))):
            raise FloatingPointError(f"calibration: non-finite loss or gradient at iteration {k} "
                                     f"(values {values_of(theta)})")
        record(k, theta, value, grad)
        if value <= loss_tol:
            reason = "loss_tol"
            break
        if k == max_iterations:
            break
        if optimizer is None:
            found = _bfgs_step(evaluate, theta, value, grad, inverse_hessian, max_step)
            if found is None:
                reason = "line_search"
                break
            step, new_value, new_grad, inverse_hessian = found
        else:
            updates, state = update(jnp.asarray(grad), state, jnp.asarray(theta))
            step = np.asarray(updates, np.float64)
            new_value, new_grad = evaluate(theta + step)
        theta, value, grad = theta + step, new_value, new_grad
        if float(np.max(np.abs(step))) <= step_tol:
            reason = "step_tol"
            record(k + 1, theta, value, grad)
            break
    fitted = params
    for n in names:
        fitted = params_mod.replace(fitted, n, values_of(theta)[n])
    return Calibration(names, {n: start[n] for n in names}, values_of(theta), fitted, history,
                       len(history) - 1, reason)
