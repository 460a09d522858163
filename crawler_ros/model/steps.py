"""The steps of a schedule: a constant rate held for a duration, and repeats of steps.

The plain values every schedule is made of (``schedule`` parses files into them, ``commands``
turns targets and trajectories into them, ``strategies`` builds gaits from them); they depend
on nothing but the parameter checks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

from .params import ModelError, finite_number, finite_vector


@dataclass(frozen=True)
class Step:
    """Hold ``eps_rate`` (one value per segment, 1/s) for ``duration`` seconds.

    Validated on construction (finite rates, finite duration >= 0), so that a schedule's
    steps need no checking each time they are played.
    """

    duration: float
    eps_rate: tuple[float, ...]

    def __post_init__(self) -> None:
        duration = finite_number("duration", self.duration)
        if duration < 0.0:
            raise ModelError("duration", f"must be >= 0, got {duration!r}")
        object.__setattr__(self, "duration", duration)
        object.__setattr__(self, "eps_rate", finite_vector("eps_rate", self.eps_rate))


@dataclass(frozen=True)
class Repeat:
    """Play ``body`` ``count`` times."""

    count: int
    body: tuple[Item, ...]


Item = Union[Step, Repeat]
