"""Open-loop gaits: a period of phases played on a clock, in integer nanoseconds."""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

from ..model import ModelError, Step
from ..timebase import MAX_NS, MAX_SECONDS, to_ns


@dataclass(frozen=True)
class PhaseAt:
    """What the gait commands at one instant."""

    rate: tuple[float, ...]
    period: int  # 0-based period index
    phase: int  # 0-based phase index within the period


class PhaseTable:
    """The phases of one period; ``at(offset_ns)`` gives the rate ``offset_ns`` after the start.

    Phase boundaries are integer nanoseconds, so a phase switch lands exactly on a tick
    whenever the phase durations are multiples of the tick.
    """

    def __init__(self, phases: Sequence[Step], periods: int = 0) -> None:
        if not phases:
            raise ModelError("gait", "needs at least one phase")
        self.phases = list(phases)
        self.periods = periods  # 0 = forever
        self.ends: list[int] = []
        total = 0
        for i, p in enumerate(self.phases):
            if not p.duration <= MAX_SECONDS:  # a phase is played in int64 nanoseconds
                raise ModelError(f"gait.phases[{i}].duration", f"must be <= {MAX_SECONDS:g} "
                                                               f"s, got {p.duration:g}")
            ns = to_ns(p.duration)
            if ns <= 0:
                raise ModelError(f"gait.phases[{i}].duration", "must be > 0 (at least 1 ns)")
            total += ns
            self.ends.append(total)
        if total > MAX_NS:
            raise ModelError("gait", f"a period of {total / 1e9:g} s is longer than int64 "
                                     "nanoseconds hold")
        self.period_ns = total

    def at(self, offset_ns: int) -> PhaseAt | None:
        """The phase active at ``offset_ns`` after the start; None once all periods are done."""
        if offset_ns < 0:
            offset_ns = 0
        period, within = divmod(offset_ns, self.period_ns)
        if self.periods and period >= self.periods:
            return None
        phase = bisect.bisect_right(self.ends, within)
        return PhaseAt(self.phases[phase].eps_rate, period, phase)

    def stroke_per_period(self) -> float:
        """Total variation of eps over one period: sum over phases of |rate|_1 * duration."""
        return sum(sum(abs(r) for r in p.eps_rate) * p.duration for p in self.phases)
