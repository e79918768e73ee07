"""Stopping a run cleanly on a signal: SIGINT (Ctrl-C) and SIGTERM, caught while a run
goes, let the chunk in flight finish so that the run's frames, records and summary are
written up to it; a second Ctrl-C interrupts at once."""

import contextlib
import signal
import threading


class Flag:
    """The signal caught (its name, "SIGINT" or "SIGTERM"), or None."""

    signal: str | None = None


@contextlib.contextmanager
def trapped():
    """While inside, SIGINT and SIGTERM set the yielded :class:`Flag` instead of stopping
    the process (outside the main thread, where Python cannot catch signals: nothing)."""
    flag = Flag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def caught(signum, _frame):
        if flag.signal is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        flag.signal = signal.Signals(signum).name

    previous = {s: signal.signal(s, caught) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield flag
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
