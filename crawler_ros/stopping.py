"""Stop signals, one way for every executable: SIGINT, SIGTERM and SIGHUP end a run as Ctrl-C
does, with status 128 + the signal's number (130, 143, 129) when they cut work short.

Service managers and containers send SIGTERM, a closed terminal SIGHUP, the keyboard SIGINT;
all three are handled alike. While ``installed()`` is in force:

- by default the first stop signal raises ``Interrupted`` (a ``KeyboardInterrupt``, so every
  ``except KeyboardInterrupt`` of the code handles SIGTERM like Ctrl-C) in the main thread,
  wherever it is: importing, checking, solving in C;
- inside ``deferred()`` it is only noted, and a loop that polls ``requested()`` stops at a
  point of its choosing: between two callbacks of an executor, never inside a bag write.

Only the first stop signal asks: the next one ends the process at once (the signal's default
action), should finishing hang (a bag left unfinished then, as after SIGKILL, is completed by
``crawler-ros repair``). A signal that was ignored when the process started (``nohup``, a
background job of a non-interactive shell) stays ignored. No ROS import.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from types import FrameType

#: The signals that stop a run, in the order they are installed.
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: A handler as ``signal.signal`` takes it (``getsignal``'s None, one set in C, is put back as
#: SIG_DFL).
Handler = Callable[[int, FrameType | None], object] | int | signal.Handlers


class Interrupted(KeyboardInterrupt):
    """A stop signal arrived (SIGINT, SIGTERM or SIGHUP): the run ends, cut short."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signal_name(signum))
        self.signum = int(signum)


def signal_of(stop: int | BaseException) -> int:
    """The stop signal: a number as it is, an ``Interrupted``'s own, SIGINT for a bare
    KeyboardInterrupt (Python's own Ctrl-C)."""
    if isinstance(stop, int):
        return stop
    return stop.signum if isinstance(stop, Interrupted) else int(signal.SIGINT)


def signal_name(stop: int | BaseException) -> str:
    """``Ctrl-C`` for SIGINT, ``SIGTERM`` for 15 (the number if the system has no name)."""
    signum = signal_of(stop)
    if signum == signal.SIGINT:
        return "Ctrl-C"
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def exit_status(stop: int | BaseException) -> int:
    """The exit status of a run that a signal cut short: 128 + its number, as shells say."""
    return 128 + signal_of(stop)


class _State:
    def __init__(self) -> None:
        self.first: int | None = None  # the first stop signal received
        self.deferring = 0  # depth of deferred() sections
        self.installed = 0  # depth of installed() sections
        self.ours: list[int] = []  # the signals our handler is installed for


_state = _State()


def _handler(signum: int, _frame: FrameType | None) -> None:
    if _state.first is not None:
        return  # (the handlers are the default ones by now; a signal on its way)
    _state.first = signum
    for sig in _state.ours:  # the next one ends the process, should finishing hang
        signal.signal(sig, signal.SIG_DFL)
    if not _state.deferring:
        raise Interrupted(signum)


def requested() -> int | None:
    """The stop signal received so far, or None."""
    return _state.first


def check() -> None:
    """Raise ``Interrupted`` if a stop signal was received (a safe point of a loop)."""
    if _state.first is not None:
        raise Interrupted(_state.first)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Inside: a stop signal is only noted (``requested()``), not raised; on leaving, a
    signal noted inside is left for the caller to look at (nothing is raised)."""
    _state.deferring += 1
    try:
        yield
    finally:
        _state.deferring -= 1


@contextlib.contextmanager
def installed() -> Iterator[None]:
    """Our handlers for the stop signals (those not ignored at start), the previous ones
    back on leaving; nested sections keep the outermost's. Outside the main thread (where
    Python allows no handler) nothing is installed, and stopping is left to whoever owns
    the main thread."""
    previous: dict[int, Handler] = {}
    outermost = _state.installed == 0
    _state.installed += 1
    if outermost and threading.current_thread() is threading.main_thread():
        _state.first, _state.deferring, _state.ours = None, 0, []
        for sig in STOP_SIGNALS:
            current = signal.getsignal(sig)
            if current == signal.SIG_IGN:
                continue  # nohup, or a background job: the parent wants it ignored
            previous[sig] = signal.SIG_DFL if current is None else current  # set in C
            signal.signal(sig, _handler)
            _state.ours.append(sig)
    try:
        yield
    finally:
        _state.installed -= 1
        for number, handler in previous.items():
            signal.signal(number, handler)
        if previous:
            _state.ours = []
