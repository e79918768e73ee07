"""Calibration of parameters by gradient descent (optax) on a loss of a run's record.

:func:`calibrate` minimises ``loss(params)`` over the named leaves of ``params``, each
optimised as an unconstrained theta: value = exp(theta) for a positive parameter (log
space), or lo (hi / lo)^sigmoid(theta) inside ``bounds``; one compiled iteration serves
every start of the same loss. The default optimiser is
L-BFGS with a zoom line search (a handful of parameters, a smooth loss); any optax
gradient transformation can be passed instead. :func:`record_loss` builds the usual loss,
the relative mean-square misfit of a simulated sensor record against a target.
"""

import functools
import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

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


def record_loss(scene, n_steps: int, sensor: Callable, target, *, record_every: int = 1,
                chunk: int | None = None) -> Callable:
    """``loss(params)``: mean (sensor - target)^2 / mean target^2 of ``sensor(final,
    records)`` from :func:`jaxfsi.rollout` of ``n_steps`` steps against ``target`` (the same
    shape). Pure and jit-able."""
    from .simulate import rollout

    target = jnp.asarray(target)
    scale = jnp.maximum(jnp.mean(target ** 2), jnp.finfo(target.dtype).tiny)

    def loss(params):
        final, records = rollout(scene, params, n_steps, record_every=record_every, chunk=chunk)
        misfit = sensor(final, records) - target
        return jnp.mean(misfit ** 2) / scale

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


_LBFGS = optax.lbfgs()


@functools.lru_cache(maxsize=16)
def _iteration(loss, params_tree, names, transforms, optimizer):
    """The compiled iteration theta, state -> (theta, state, loss, gradient)."""
    def objective(theta, params):
        p = params
        for k, n in enumerate(names):
            p = params_mod.replace(p, n, transforms[k](theta[k]))
        return loss(p)

    value_and_grad = optax.value_and_grad_from_state(objective)

    @jax.jit
    def iterate(theta, state, params):
        value, grad = value_and_grad(theta, params, state=state)
        updates, state = optimizer.update(grad, state, theta, value=value, grad=grad,
                                          value_fn=lambda t: objective(t, params))
        return optax.apply_updates(theta, updates), state, value, grad

    return iterate, jax.jit(objective)


def calibrate(loss: Callable, params, names: str | Sequence[str], *, start: dict | None = None,
              bounds: dict | None = None, log_space: bool | dict = True, optimizer=None,
              max_iterations: int = 50, loss_tol: float = 1e-12, step_tol: float = 1e-7,
              callback: Callable | None = None) -> Calibration:
    """Fit the leaves ``names`` ("solid.E", "c0"; a solid scene's "E") of ``params`` by
    minimising ``loss(params)``.

    start: initial values by name (default the values in ``params``); bounds: (lo, hi)
    by name; log_space: optimise log(value) (all, or a dict by name; needs positive
    values). Stops when the loss falls to ``loss_tol``, when an iteration moves no theta
    by more than ``step_tol`` (a relative change of the value, in log space), or after
    ``max_iterations``. ``callback(entry)`` sees each history entry.
    """
    names = (names,) if isinstance(names, str) else tuple(names)
    for name in names:
        params_mod.get(params, name)  # unknown names raise here
    start = {n: float(np.asarray(params_mod.get(params, n)).reshape(-1)[0]) for n in names} | (start or {})
    bounds = bounds or {}
    logs = {n: log_space if isinstance(log_space, bool) else log_space.get(n, True) for n in names}
    bounds = {n: tuple(float(b) for b in v) for n, v in bounds.items()}
    maps = {n: _transform(bounds.get(n), logs[n]) for n in names}
    for n in names:
        low, high = bounds.get(n, (0.0 if logs[n] else -math.inf, math.inf))
        if not low < start[n] < high:
            raise ValueError(f"the start of {n}, {start[n]}, must lie in ({low}, {high})")
    optimizer = _LBFGS if optimizer is None else optimizer
    iterate, objective = _iteration(loss, jax.tree.structure(params), names,
                                    tuple(maps[n][0] for n in names), optimizer)
    dtype = jnp.result_type(float)
    theta = jnp.asarray([maps[n][1](start[n]) for n in names], dtype)
    state = optimizer.init(theta)

    def values_of(theta):
        return {n: float(maps[n][0](theta[k])) for k, n in enumerate(names)}

    history, reason = [], "max_iterations"
    for k in range(max_iterations + 1):
        if k == max_iterations:
            value, grad = objective(theta, params), jnp.full_like(theta, jnp.nan)
        else:
            new, state, value, grad = iterate(theta, state, params)
        value = float(value)
        if not np.isfinite(value) or (k < max_iterations and not np.all(np.isfinite(np.asarray(grad)))):
            raise FloatingPointError(f"calibration: non-finite loss or gradient at iteration {k} "
                                     f"(values {values_of(theta)})")
        entry = {"iteration": k, "loss": value, "values": values_of(theta),
                 "grad_norm": float(jnp.linalg.norm(grad))}
        history.append(entry)
        if callback is not None:
            callback(entry)
        if value <= loss_tol:
            reason = "loss_tol"
            break
        if k == max_iterations:
            break
        step = float(jnp.max(jnp.abs(new - theta)))
        theta = new
        if step <= step_tol:
            reason = "step_tol"
            value = float(objective(theta, params))
            history.append({"iteration": k + 1, "loss": value, "values": values_of(theta),
                            "grad_norm": float("nan")})
            break
    fitted = params
    for n in names:
        fitted = params_mod.replace(fitted, n, values_of(theta)[n])
    return Calibration(names, {n: start[n] for n in names}, values_of(theta), fitted, history,
                       len(history) - 1, reason)
