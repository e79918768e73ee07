"""Counting XLA compilations, so a run can report that its step compiled once
(``summary.json``'s ``metrics.n_recompiles``)."""

import contextlib

import jax

_EVENT = "/jax/core/compile/backend_compile_duration"


@contextlib.contextmanager
def counting():
    """A context whose value, a one-item list, holds the number of backend compilations
    made inside it (any function, this thread or another)."""
    count = [0]

    def listen(event, duration, **_):
        if event == _EVENT:
            count[0] += 1

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield count
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
