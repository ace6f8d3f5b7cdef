"""SIGINT and SIGTERM noted, then raised where it is safe, instead of wherever the main thread is.

Python runs a signal handler between any two bytecodes of the main thread. Raised inside a
frame's send (the embedded arm answers in it), a KeyboardInterrupt can leave a queue's lock
taken between its acquire and its `with`, and the stop that follows hangs on that lock (seen
with Ctrl-C in lockstep runs, where the main thread is nearly always in such code). So, from
start-up to the stop, a signal is only noted; the start-up sequence and the loop raise it at
points of their own, as the same KeyboardInterrupt (Terminated for SIGTERM) as before.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

NOTED = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C, so that both end in the same safe stop."""


class NotedSignal:
    """The first SIGINT or SIGTERM that came, as the exception it means."""

    def __init__(self) -> None:
        self.pending: KeyboardInterrupt | None = None

    def note(self, signum: int, frame: object) -> None:
        if self.pending is None:
            self.pending = Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()

    def check(self) -> None:
        """Raise the noted signal, if one came."""
        if self.pending is not None:
            raise self.pending


@contextlib.contextmanager
def signals_noted() -> Iterator[NotedSignal]:
    """Note SIGINT and SIGTERM while inside; the previous handlers come back after. Off the
    main thread, where signals are not handled, nothing is installed."""
    noted = NotedSignal()
    if threading.current_thread() is not threading.main_thread():
        yield noted
        return
    previous = {sig: signal.signal(sig, noted.note) for sig in NOTED}
    try:
        yield noted
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
