"""Time in one place: integer nanoseconds (stamps, the clock, the bag) and float seconds (the
solver), converted here only. No ROS import.

Simulated time is kept in integer nanoseconds so that ticks are exact multiples of the period;
the solver takes durations in seconds. ``seconds`` is the one ns -> s conversion: a recorded run
and its re-simulation convert alike, so they agree bit for bit.
"""

from __future__ import annotations

NS = 1_000_000_000


def seconds(ns: int) -> float:
    """Integer nanoseconds -> seconds (every duration handed to the solver)."""
    return ns * 1e-9


def to_ns(s: float) -> int:
    """Seconds -> integer nanoseconds, rounded (0.3 s is 300_000_000 ns, not one less)."""
    return round(s * NS)


def period_ns(hz: float) -> int:
    """The period of a rate in Hz, in integer nanoseconds (at least 1)."""
    return max(1, round(NS / hz))


def split_ns(ns: int) -> tuple[int, int]:
    """Integer nanoseconds -> (sec, nanosec) of a ``builtin_interfaces/Time``."""
    return ns // NS, ns % NS


def stamp_ns(stamp: object) -> int:
    """A ``builtin_interfaces/Time`` or ``Duration`` (anything with ``sec`` and ``nanosec``)
    -> nanoseconds."""
    return int(stamp.sec) * NS + int(stamp.nanosec)  # type: ignore[attr-defined]
