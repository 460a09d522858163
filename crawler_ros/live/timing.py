"""When the bridge sends what: the clients' time, and the scene at its rate. No ROS import.

``ServerTime`` is the time the clients see: the simulation time once ``/clock`` is heard (a
simulator in sim or lock-step mode, a replay with ``publish_clock``), wall time once no
``/clock`` has come for a grace period (never wall time first and then back to sim time).
``ScenePacer`` says when a scene is due (at most ``rate`` a wall second) and whether the
state to draw changed since the last one (a paused simulator is not drawn again and again).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable

from .. import timebase

#: Seconds without /clock after which the clients get wall time.
WALL_TIME_GRACE_S = 1.0
#: After a replay's jump, the first /clock taken is within this much bag time of it (ns).
SEEK_WINDOW_NS = 1_000_000_000


class ServerTime:
    """The clients' current time (ns)."""

    def __init__(self, grace_s: float = WALL_TIME_GRACE_S,
                 wall_ns: Callable[[], int] = time.time_ns,
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        self._wall_ns = wall_ns
        self._monotonic = monotonic
        self._wall_after = monotonic() + grace_s
        self._clock_ns: int | None = None
        self._seek: int | None = None

    def heard(self, clock_ns: int) -> None:
        """A ``/clock`` message. After a jump, the first one taken is one from the jump on
        (within SEEK_WINDOW_NS of it): ``/clock`` and the replay's progress are two topics,
        so a ``/clock`` from before the jump may arrive after it; those that follow the
        first one taken come in order (one publisher, one reliable topic)."""
        if self._seek is not None:
            if not self._seek <= clock_ns <= self._seek + SEEK_WINDOW_NS:
                return
            self._seek = None
        self._clock_ns = int(clock_ns)

    def seeked(self, clock_ns: int) -> None:
        """A replay jumped to ``clock_ns`` (a seek, a new loop): the time is that now."""
        self._seek = self._clock_ns = int(clock_ns)

    @property
    def clock_ns(self) -> int | None:
        """The last ``/clock`` heard, or None."""
        return self._clock_ns

    def now_ns(self) -> int:
        """Simulation time once /clock is heard, else wall time."""
        clock = self._clock_ns
        return clock if clock is not None else self._wall_ns()

    def broadcastable(self) -> bool:
        """True once the time may go to the clients: /clock heard, or the grace period over."""
        return self._clock_ns is not None or self._monotonic() > self._wall_after


class ScenePacer:
    """Scenes at most ``rate`` per wall second (0: none), only for a state not drawn yet."""

    def __init__(self, rate: float, monotonic_ns: Callable[[], int] = time.monotonic_ns
                 ) -> None:
        self.rate = float(rate)
        self._period_ns = timebase.period_ns(self.rate) if self.rate > 0 else 0
        self._monotonic_ns = monotonic_ns
        self._next = 0
        self._last: Hashable | None = None

    @property
    def enabled(self) -> bool:
        """False for ``rate`` 0 (no scene)."""
        return self._period_ns > 0

    def due(self) -> bool:
        """True (and the next one a period later) if a scene may be sent now."""
        if not self._period_ns:
            return False
        now = self._monotonic_ns()
        if now < self._next:
            return False
        self._next = now + self._period_ns
        return True

    def new(self, key: Hashable) -> bool:
        """True (and remembered) if ``key`` (time and state) differs from the last drawn."""
        if key == self._last:
            return False
        self._last = key
        return True

    def invalidate(self) -> None:
        """Draw the next state even if unchanged (a newcomer, another model)."""
        self._last = None
