"""SIGTERM and SIGHUP handled like Ctrl-C: the one home of how a command is told to stop.

Service managers, containers and batch schedulers stop a job with SIGTERM; closing its
terminal sends SIGHUP. Inside ``stop_signals()`` both raise ``Interrupted``, a
``KeyboardInterrupt``, so the code that finishes or names its files on Ctrl-C does the same
for them; the exit status is 128 + the signal's number (130, 143, 129), as a shell reports a
process the signal ended. A second such signal ends the process at once (the default action).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """A stop signal other than SIGINT, raised where the main thread was."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def exit_status(e: KeyboardInterrupt) -> int:
    """128 + the signal that stopped the command (SIGINT for a plain KeyboardInterrupt)."""
    return 128 + int(getattr(e, "signum", signal.SIGINT))


def signal_name(e: KeyboardInterrupt) -> str:
    """``SIGTERM``, ``SIGHUP`` or ``Ctrl-C``."""
    signum = getattr(e, "signum", None)
    return "Ctrl-C" if signum is None else signal.Signals(signum).name


@contextmanager
def stop_signals() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise ``Interrupted`` (once; the handlers before
    are restored on leaving). Outside the main thread, a no-op (Python's rule for handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum: int, _frame: FrameType | None) -> None:
        for s in STOP_SIGNALS:  # the next one ends the process, should cleaning up hang
            signal.signal(s, signal.SIG_DFL)
        raise Interrupted(signum)

    previous = {s: signal.signal(s, stop) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
