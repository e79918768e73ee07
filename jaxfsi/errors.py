"""What stops a run: the exceptions the host raises and the status bits a compiled step
sets for it to read.

A step never raises: it sets bits of its state's status word (:class:`Failure`, one
member a cause, each carrying its message) and records the first step that set one; the
driver reads the word once per compiled chunk and raises :class:`SimulationError` with
the messages of the bits set (:func:`describe`). A fixed capacity found too small (the
neighbour search's, a crack's, the spare patches') raises :class:`CapacityError`,
naming the capacity and the value to use; a signal, :class:`Stopped`. Raised by
:func:`jaxfsi.simulate`, each carries ``result``: the run up to its last good chunk.
"""

import enum
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Int


class SimulationError(RuntimeError):
    """A run blew up (non-finite values, a runaway solid, its fluid lost); the message
    names the step and the quantity."""


class CapacityError(RuntimeError):
    """A fixed capacity was exceeded during a run (the neighbour search's, a crack's)."""


class NeedsFloat64(ValueError):
    """A scene that cannot be built or run in float32 (``jaxfsi run`` then turns float64 on)."""


class Stopped(RuntimeError):
    """A run stopped by a signal (Ctrl-C's SIGINT, SIGTERM) at the end of a chunk."""

    def __init__(self, message: str, signal: str):
        super().__init__(message)
        self.signal = signal


class Failure(enum.Enum):
    """The causes of a stop, as bits of the status word; ``message`` says what happened."""

    FLUID_POSITION = (0, "position")
    FLUID_VELOCITY = (1, "velocity")
    FLUID_DENSITY = (2, "density")
    SOLID_NONFINITE = (3, "non-finite displacement of the solid")
    SOLID_RUNAWAY = (4, "a runaway solid (a boundary particle farther outside the domain than its size)")
    FLUID_LOST = (5, "more than the allowed fraction of the fluid excluded")

    def __init__(self, shift: int, message: str):
        self.bit = 1 << shift
        self.message = message

    def where(self, happened: jax.Array) -> jax.Array:
        """The member's bit (int32) where ``happened``, else 0."""
        return jnp.where(happened, self.bit, 0).astype(jnp.int32)


#: the fluid's non-finite fields, in the order of their bits
FLUID_FIELDS = (Failure.FLUID_POSITION, Failure.FLUID_VELOCITY, Failure.FLUID_DENSITY)


def nonfinite(word: int) -> bool:
    """Whether the status ``word`` says a NaN or Inf appeared (in the fluid or the solid)."""
    return any(word & m.bit for m in (*FLUID_FIELDS, Failure.SOLID_NONFINITE))


def raised(word: int) -> list[Failure]:
    """The members whose bits are set in the status ``word``."""
    return [member for member in Failure if word & member.bit]


def describe(word: int, fluid_lost: str = "") -> str:
    """The status ``word`` in words: the fluid's non-finite fields joined in one phrase,
    then each other cause (``fluid_lost``: the details that replace FLUID_LOST's message)."""
    causes = raised(word)
    fields = [m.message for m in causes if m in FLUID_FIELDS]
    what = [f"non-finite {' and '.join(fields)} of a fluid particle"] if fields else []
    for member in causes:
        if member not in FLUID_FIELDS:
            what.append(fluid_lost if member is Failure.FLUID_LOST and fluid_lost else member.message)
    return " and ".join(what)


#: why a fluid particle is excluded, in the order of ``Status.excluded``
EXCLUSION_CAUSES = ("left_domain", "density", "speed")


class Status(NamedTuple):
    """A run's guards: fluid particles excluded per cause (3,: :data:`EXCLUSION_CAUSES`:
    left the domain, density out of bounds, too fast), the status word (:class:`Failure`
    bits), the first step that set a bit and the first where a neighbour capacity
    overflowed (-1: none)."""

    excluded: Int[Array, "3"]
    nonfinite: Int[Array, ""]
    nonfinite_step: Int[Array, ""]
    overflow_step: Int[Array, ""]

    def excluded_by_cause(self) -> dict[str, int]:
        """The fluid particles excluded so far, by cause (host ints)."""
        return dict(zip(EXCLUSION_CAUSES, np.asarray(self.excluded).tolist()))


def first(recorded, happened, step):
    """The first step something happened at: ``recorded`` (-1 until then), else ``step``
    where ``happened``."""
    return jnp.where((recorded < 0) & happened, step, recorded)


def flag(status: Status, bits, step) -> Status:
    """``status`` with the status bits ``bits`` set at step ``step``."""
    return status._replace(nonfinite=status.nonfinite | bits,
                           nonfinite_step=first(status.nonfinite_step, bits > 0, step))
