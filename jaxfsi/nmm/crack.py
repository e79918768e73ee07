"""Cracks as polylines with tips, held in the scan carry with a fixed capacity, so that a
growing crack never changes an array's shape (no recompilation).

A :class:`Cracks` holds every segment [m] with the crack it belongs to and the mode that
made it (:data:`INITIAL` for the scene's given segments, else the
:mod:`.fracture` criterion's TENSION or SHEAR), and one tip per crack with its heading
(the unit direction of its last segment). :func:`grow` appends a segment at a tip; a
growth event with no free slot sets ``overflow`` instead, which the host reports with
:func:`check`, naming the capacity and the value to pass.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..errors import CapacityError
from .fracture import SHEAR, TENSION

#: the mode of a segment the scene gave (not grown)
INITIAL = 0


class Cracks(eqx.Module):
    """``segments`` (S, 2, 2) [m] (end points), ``owner`` (S,) the crack of each (-1: a
    free slot), ``mode`` (S,), ``count`` () used slots; ``tip`` (T, 2) [m] and ``heading``
    (T, 2) of each crack's growing end, ``active`` (T,) whether it may still grow;
    ``overflow`` () a growth event that found no free slot."""

    segments: jax.Array
    owner: jax.Array
    mode: jax.Array
    count: jax.Array
    tip: jax.Array
    heading: jax.Array
    active: jax.Array
    overflow: jax.Array

    @property
    def capacity(self) -> int:
        return self.segments.shape[0]


def from_polylines(polylines, capacity: int, dtype=None) -> Cracks:
    """The scene's cracks (polylines (k >= 2, 2) [m]), each growing from its last vertex,
    with room for ``capacity`` segments in all. Refused when a polyline is malformed, has
    a zero-length segment, or the capacity cannot hold the given segments."""
    dtype = dtype or jnp.result_type(float)
    lines = [np.asarray(p, np.float64) for p in polylines]
    for k, line in enumerate(lines):
        if line.ndim != 2 or line.shape[0] < 2 or line.shape[1] != 2 or not np.all(np.isfinite(line)):
            raise ValueError(f"crack {k} must be a finite polyline of shape (k >= 2, 2), got {line.shape}")
        if np.any(np.linalg.norm(np.diff(line, axis=0), axis=1) == 0):
            raise ValueError(f"crack {k} has a zero-length segment")
    given = sum(len(line) - 1 for line in lines)
    if not (isinstance(capacity, int) and capacity >= given):
        raise ValueError(f"the crack capacity ({capacity}) must be an integer of at least the {given} "
                         f"segments given")
    segments = np.zeros((capacity, 2, 2))
    owner = -np.ones(capacity, np.int32)
    row = 0
    for k, line in enumerate(lines):
        n = len(line) - 1
        segments[row:row + n] = np.stack([line[:-1], line[1:]], axis=1)
        owner[row:row + n] = k
        row += n
    tip = np.array([line[-1] for line in lines]).reshape(-1, 2)
    last = np.array([line[-1] - line[-2] for line in lines]).reshape(-1, 2)
    heading = last / np.linalg.norm(last, axis=1, keepdims=True) if len(lines) else last
    return Cracks(jnp.asarray(segments, dtype), jnp.asarray(owner), jnp.full(capacity, INITIAL, jnp.int32),
                  jnp.int32(given), jnp.asarray(tip, dtype), jnp.asarray(heading, dtype),
                  jnp.ones(len(lines), bool), jnp.zeros((), bool))


def grow(cracks: Cracks, crack, point, mode, grows=True) -> Cracks:
    """Crack ``crack``'s tip moved to ``point`` (2,) [m] by a new segment made in ``mode``,
    where ``grows`` (and the crack is active); no free slot: unchanged but ``overflow``.
    Traceable (``crack``, ``mode`` and ``grows`` may be traced)."""
    grows = jnp.asarray(grows) & cracks.active[crack]
    room = cracks.count < cracks.capacity
    write = grows & room
    slot = jnp.where(write, cracks.count, cracks.capacity)  # out of range: dropped
    start = cracks.tip[crack]
    step = point - start
    length = jnp.sqrt(jnp.sum(step * step))
    heading = jnp.where(length > 0, step / jnp.where(length > 0, length, 1.0), cracks.heading[crack])
    return Cracks(
        cracks.segments.at[slot].set(jnp.stack([start, point]), mode="drop"),
        cracks.owner.at[slot].set(jnp.asarray(crack, cracks.owner.dtype), mode="drop"),
        cracks.mode.at[slot].set(jnp.asarray(mode, cracks.mode.dtype), mode="drop"),
        cracks.count + write.astype(cracks.count.dtype),
        cracks.tip.at[crack].set(jnp.where(write, point, start)),
        cracks.heading.at[crack].set(jnp.where(write, heading, cracks.heading[crack])),
        cracks.active,
        cracks.overflow | (grows & ~room))


def lengths(cracks: Cracks):
    """Crack length [m] in all and the share of the grown length made in tension."""
    d = cracks.segments[:, 1] - cracks.segments[:, 0]
    each = jnp.sqrt(jnp.sum(d * d, axis=-1)) * (cracks.owner >= 0)
    grown = jnp.sum(jnp.where((cracks.mode == TENSION) | (cracks.mode == SHEAR), each, 0.0))
    tension = jnp.sum(jnp.where(cracks.mode == TENSION, each, 0.0))
    return jnp.sum(each), jnp.where(grown > 0, tension / jnp.where(grown > 0, grown, 1.0), 0.0)


def check(cracks: Cracks) -> None:
    """Raise on the host if a growth event found no free segment slot."""
    if bool(cracks.overflow):
        raise CapacityError(f"crack_capacity={cracks.capacity} is too small: a crack grew past it; rerun "
                            f"with crack_capacity >= {2 * cracks.capacity}")
