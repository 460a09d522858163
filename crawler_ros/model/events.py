"""Per-leg slip states, the regime of the crawler, and slip events."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

from .polytope import Bound, Face


class Slip(IntEnum):
    """What a leg is doing."""

    BACKWARD = -1
    STILL = 0
    FORWARD = 1

    @property
    def char(self) -> str:
        """``+`` forward, ``-`` backward, ``0`` still (the ``state/regime`` alphabet)."""
        return "-0+"[self.value + 1]


def slip_of(velocity: float) -> Slip:
    """The slip state of a leg moving at ``velocity`` (already cleaned of round-off)."""
    return Slip.FORWARD if velocity > 0.0 else Slip.BACKWARD if velocity < 0.0 else Slip.STILL


class Event(NamedTuple):
    """Leg ``leg`` (0-based) changed from ``before`` to ``after`` at ``time``, exactly.

    A NamedTuple: runs record one per slip change, and these are cheap to make.
    """

    time: float
    leg: int
    before: Slip
    after: Slip

    def as_dict(self) -> dict[str, object]:
        """A JSON-friendly form, legs 1-based as in the paper."""
        return {"time": self.time, "leg": self.leg + 1, "from": self.before.char,
                "to": self.after.char}


@dataclass(frozen=True)
class Regime:
    """The crawler's regime: per-leg slip, the active faces of K, and uniqueness."""

    slip: tuple[Slip, ...]
    active: tuple[Bound, ...]
    unique: bool

    @property
    def code(self) -> str:
        """One character per leg, e.g. ``0+0``; ``000`` is stasis."""
        return "".join(s.char for s in self.slip)

    @property
    def faces(self) -> list[Face]:
        """The faces of K the tension sits on."""
        return [Face(j, b) for j, b in enumerate(self.active) if b != Bound.NONE]

    @property
    def stasis(self) -> bool:
        """True if no leg slides."""
        return all(s == Slip.STILL for s in self.slip)
