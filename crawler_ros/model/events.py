"""Per-leg slip states, the regime of the crawler, and slip events.

The solver records events in ``cr_record_slip()`` of ``csrc/events.c``, as columns; ``EventLog``
turns them into ``Event`` tuples only when asked.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from enum import IntEnum
from typing import IO, TYPE_CHECKING, NamedTuple

from .polytope import Bound, Face

if TYPE_CHECKING:
    import numpy as np

    from ._kernel import Solver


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


class EventLog:
    """The slip events a ``Crawler`` recorded, held as columns by the solver.

    A sequence of ``Event`` (made on demand, one per access); ``columns()`` gives numpy
    arrays without making any. ``clear()`` drops them (the count in ``event_count`` stays).
    """

    def __init__(self, solver: Solver) -> None:
        self._solver = solver

    def __len__(self) -> int:
        return self._solver.event_len

    def __getitem__(self, i: int) -> Event:
        return Event(*self._solver.event(i))

    def __iter__(self) -> Iterator[Event]:
        get = self._solver.event
        return (Event(*get(i)) for i in range(len(self)))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, (EventLog, list, tuple)):
            return list(self) == list(other)
        return NotImplemented

    # (with __eq__ and no __hash__ of its own, an EventLog is unhashable, as a list is)

    def __repr__(self) -> str:
        return f"EventLog({len(self)} events)"

    def clear(self) -> None:
        """Drop the recorded events."""
        self._solver.clear_events()

    def columns(self) -> EventColumns:
        """``time`` (float64), ``leg`` (int32, 0-based), ``before``/``after`` (int8 slips)."""
        import numpy as np

        t, leg, before, after = self._solver.events()
        return EventColumns(np.frombuffer(t, np.float64), np.frombuffer(leg, np.int32),
                            np.frombuffer(before, np.int8), np.frombuffer(after, np.int8))


class EventColumns(NamedTuple):
    """Recorded events as numpy columns (read-only views)."""

    time: np.ndarray
    leg: np.ndarray
    before: np.ndarray
    after: np.ndarray


#: Events written per chunk by ``write_event_items`` (bounds the memory of one chunk).
JSON_CHUNK = 65536


def write_event_items(log: EventLog, stream: IO[str]) -> int:
    """Write ``log``'s events as ``Event.as_dict()`` JSON objects joined by ``, ``; the count.

    The text between the brackets of ``json.dumps([e.as_dict() for e in log])``, streamed
    from the columns in chunks without making one ``Event`` per event.
    """
    import numpy as np

    cols = log.columns()
    if not np.isfinite(cols.time).all():
        raise ValueError("event times are not finite")
    chars = ("-", "0", "+")
    count = len(cols.time)
    for start in range(0, count, JSON_CHUNK):
        stop = min(count, start + JSON_CHUNK)
        times = cols.time[start:stop].tolist()
        legs = (cols.leg[start:stop].astype(np.int64) + 1).tolist()
        before = cols.before[start:stop].tolist()
        after = cols.after[start:stop].tolist()
        text = ", ".join(
            f'{{"time": {t!r}, "leg": {j}, "from": "{chars[a + 1]}", "to": "{chars[b + 1]}"}}'
            for t, j, a, b in zip(times, legs, before, after))
        stream.write(text if start == 0 else ", " + text)
    return count

