"""The engine's view of time: a monotonic clock for pacing and a stamp clock for wall mode.

Injected, so that tests drive time by hand (``ManualClock``) and the node uses the machine's
(``SystemClock``). Waiting is the driver's business: the engine only says how long until it
has something to do (``Engine.wait_s``), and the driver waits in bounded, interruptible slices.
"""

from __future__ import annotations

import time
from typing import Protocol

from ..timebase import to_ns


class Clock(Protocol):
    """What the engine reads time from."""

    def now_ns(self) -> int:
        """Monotonic nanoseconds (pacing, timeouts, marker throttle)."""

    def stamp_ns(self) -> int:
        """Wall-clock nanoseconds since the epoch (state stamps in wall mode)."""


class SystemClock:
    """The machine's clocks (``time.monotonic_ns``, ``time.time_ns``: ROS system time)."""

    def now_ns(self) -> int:
        """Monotonic nanoseconds."""
        return time.monotonic_ns()

    def stamp_ns(self) -> int:
        """Epoch nanoseconds."""
        return time.time_ns()


class ManualClock:
    """A clock that moves only when told to (tests); both readings move together."""

    def __init__(self, start_ns: int = 1_000_000_000, epoch_ns: int = 1_700_000_000 * 10**9):
        self.mono = start_ns
        self.offset = epoch_ns - start_ns

    def now_ns(self) -> int:
        """Monotonic nanoseconds."""
        return self.mono

    def stamp_ns(self) -> int:
        """Epoch nanoseconds."""
        return self.mono + self.offset

    def advance(self, seconds: float = 0.0, ns: int = 0) -> None:
        """Let ``seconds`` (plus ``ns``) pass."""
        self.mono += to_ns(seconds) + ns
