"""Piecewise-constant distortion-rate schedules: steps and (nested) repeats."""

from __future__ import annotations

from array import array
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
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


@dataclass(frozen=True)
class Schedule:
    """A sequence of steps and repeats, for a crawler of ``segments`` segments."""

    segments: int
    items: tuple[Item, ...]

    def steps(self) -> Iterator[Step]:
        """Every step in order, repeats unrolled lazily."""
        return _iter(self.items)

    @property
    def step_count(self) -> int:
        """How many steps ``steps()`` yields."""
        return _count(self.items)

    @property
    def duration(self) -> float:
        """The total duration in seconds."""
        return _duration(self.items)

    @cached_property
    def _program(self) -> tuple[array, array, array]:  # type: ignore[type-arg]
        durations, rates, ops = array("d"), array("d"), array("q")

        def emit(items: Sequence[Item]) -> None:
            for item in items:
                if isinstance(item, Step):
                    if len(item.eps_rate) != self.segments:
                        raise ModelError("eps_rate", f"expected {self.segments} values, "
                                                     f"got {item.eps_rate}")
                    ops.append(len(durations))
                    durations.append(item.duration)
                    rates.extend(item.eps_rate)
                else:
                    ops.extend((-1, item.count, 0))
                    start = len(ops)
                    emit(item.body)
                    ops[start - 1] = len(ops) - start

        emit(self.items)
        return durations, rates, ops

    def program(self) -> tuple[array, array, array]:  # type: ignore[type-arg]
        """The schedule as the solver plays it: columns and a program of repeats.

        ``durations`` (float64, one per written step), ``rates`` (float64, N per step) and
        ``ops`` (int64): ``i >= 0`` plays step i; ``-1, count, length`` repeats the next
        ``length`` ops ``count`` times. Repeats are expanded by the solver, never in memory.
        """
        return self._program


def _iter(items: Sequence[Item]) -> Iterator[Step]:
    for item in items:
        if isinstance(item, Step):
            yield item
        else:
            for _ in range(item.count):
                yield from _iter(item.body)


def _count(items: Sequence[Item]) -> int:
    return sum(1 if isinstance(i, Step) else i.count * _count(i.body) for i in items)


def _duration(items: Sequence[Item]) -> float:
    return sum(i.duration if isinstance(i, Step) else i.count * _duration(i.body) for i in items)


def parse_schedule(data: object, segments: int, field: str = "schedule") -> Schedule:
    """Build a Schedule from the ``schedule:`` list of a schedule file.

    Each entry is ``{duration: s, eps_rate: [...]}`` or ``{repeat: n, steps: [...]}``.
    """
    return Schedule(segments, _parse_items(data, segments, field))


def _parse_items(data: object, segments: int, field: str) -> tuple[Item, ...]:
    if not isinstance(data, Sequence) or isinstance(data, (str, bytes)):
        raise ModelError(field, "expected a list of steps")
    if not data:
        raise ModelError(field, "is empty")
    return tuple(_parse_item(d, segments, f"{field}[{i}]") for i, d in enumerate(data))


def _parse_item(data: object, segments: int, field: str) -> Item:
    if not isinstance(data, Mapping):
        raise ModelError(field, f"expected a mapping, got {data!r}")
    keys = set(data)
    if keys == {"repeat", "steps"}:
        count = data["repeat"]
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ModelError(f"{field}.repeat", f"expected a whole number >= 0, got {count!r}")
        return Repeat(count, _parse_items(data["steps"], segments, f"{field}.steps"))
    if keys == {"duration", "eps_rate"}:
        duration = finite_number(f"{field}.duration", data["duration"])
        if duration < 0.0:
            raise ModelError(f"{field}.duration", f"must be >= 0, got {duration!r}")
        rate = finite_vector(f"{field}.eps_rate", data["eps_rate"], segments)
        return Step(duration, rate)
    raise ModelError(
        field, f"expected keys {{duration, eps_rate}} or {{repeat, steps}}, got {sorted(keys)}"
    )
