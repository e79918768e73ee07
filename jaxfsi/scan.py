"""The time loop of a pure run: a ``lax.scan`` of a step, checkpointed for reverse mode.

With checkpointing, the steps run as an outer scan over chunks, each chunk an inner scan
under ``jax.checkpoint``: reverse mode keeps one state per chunk and recomputes a chunk's
states while it goes back through it, so a run of T steps in chunks of about sqrt(T)
keeps about 2 sqrt(T) states instead of T (memory measured in
``benchmarks/gradient_cost.py``).
"""

import math

import jax


def default_chunk(n_steps: int, record_every: int = 1) -> int:
    """The chunk length [steps] nearest sqrt(n_steps) that divides n_steps and is a multiple
    of record_every."""
    groups = n_steps // record_every
    divisors = [d for d in range(1, groups + 1) if groups % d == 0]
    best = min(divisors, key=lambda d: (abs(math.log(d * record_every) - 0.5 * math.log(n_steps)), d))
    return best * record_every


def checkpointed_scan(step, state, n_steps: int, *, chunk: int | None = None, record_every: int = 1,
                      checkpoint: bool = True):
    """Apply ``step(state) -> (state, record)`` ``n_steps`` times; return ``(state,
    records)`` with the record of every ``record_every``-th step stacked on axis 0
    (n_steps // record_every rows; the others' records are never computed). ``chunk``:
    steps per checkpointed chunk (default :func:`default_chunk`), ignored without
    ``checkpoint`` (reverse mode then keeps every step's state)."""
    if not (isinstance(n_steps, int) and n_steps >= 1):
        raise ValueError(f"n_steps must be a positive integer, got {n_steps!r}")
    if not (isinstance(record_every, int) and record_every >= 1) or n_steps % record_every:
        raise ValueError(f"record_every={record_every!r} must be a positive divisor of n_steps={n_steps}")
    chunk = default_chunk(n_steps, record_every) if chunk is None else chunk
    if not (isinstance(chunk, int) and chunk >= 1) or n_steps % chunk or chunk % record_every:
        raise ValueError(f"chunk={chunk!r} must divide n_steps={n_steps} and be a multiple of "
                         f"record_every={record_every}")

    def group(s, _):  # record_every steps, recording the last
        if record_every > 1:
            s = jax.lax.scan(lambda s, _: (step(s)[0], None), s, None, length=record_every - 1)[0]
        return step(s)

    if not checkpoint:
        return jax.lax.scan(group, state, None, length=n_steps // record_every)

    @jax.checkpoint
    def run_chunk(s, _):
        return jax.lax.scan(group, s, None, length=chunk // record_every)

    state, records = jax.lax.scan(run_chunk, state, None, length=n_steps // chunk)
    return state, jax.tree.map(lambda r: r.reshape((r.shape[0] * r.shape[1],) + r.shape[2:]), records)
