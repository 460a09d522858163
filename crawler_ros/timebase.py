"""Time in one place: integer nanoseconds (stamps, the clock, the bag) and float seconds (the
solver), converted here only. No ROS import.

Simulated time is kept in integer nanoseconds so that ticks are exact multiples of the period;
the solver takes durations in seconds. ``seconds`` is the one ns -> s conversion: a recorded run
and its re-simulation convert alike, so they agree bit for bit.
"""

from __future__ import annotations

from typing import Protocol

NS = 1_000_000_000

#: The largest integer nanosecond count (int64: the stamps of ROS and of the bag).
MAX_NS = 2**63 - 1
#: The longest duration a parameter may give, in seconds (31.7 years): a round bound with
#: room to spare in int64 nanoseconds (MAX_NS is 9.2e9 s), so that a stamp plus such a
#: duration still fits. The shortest positive one is 1 ns (shorter ones round to 0).
MAX_SECONDS = 1e9
MIN_SECONDS = 1e-9
#: The rates whose period (``period_ns``) is within 1 ns .. MAX_SECONDS.
MAX_HZ = 1e9
MIN_HZ = 1.0 / MAX_SECONDS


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


class Stamp(Protocol):
    """A ``builtin_interfaces/Time`` or ``Duration``: anything with ``sec`` and ``nanosec``."""

    @property
    def sec(self) -> int: ...

    @property
    def nanosec(self) -> int: ...


def stamp_ns(stamp: Stamp) -> int:
    """A ``builtin_interfaces/Time`` or ``Duration`` (anything with ``sec`` and ``nanosec``)
    -> nanoseconds."""
    return int(stamp.sec) * NS + int(stamp.nanosec)
