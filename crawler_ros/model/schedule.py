"""Piecewise-constant distortion-rate schedules: steps and (nested) repeats."""

from __future__ import annotations

from array import array
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

from . import commands
from .params import ModelError, finite_number, finite_vector
from .steps import Item, Repeat, Step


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
    def _program(self) -> tuple[array[float], array[float], array[int]]:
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

    def program(self) -> tuple[array[float], array[float], array[int]]:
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


#: Repeats nest at most this deep in a schedule file.
MAX_DEPTH = 100


def stroke(items: Sequence[Item], segments: int) -> list[float]:
    """Per segment, the total variation of eps over ``items`` (repeats counted, not expanded)."""
    out = [0.0] * segments
    for item in items:
        if isinstance(item, Step):
            for i, r in enumerate(item.eps_rate[:segments]):
                out[i] += abs(r) * item.duration
        else:
            for i, v in enumerate(stroke(item.body, segments)):
                out[i] += item.count * v
    return out


def segments_of(data: object) -> int | None:
    """N as a ``schedule:`` list says it: the length of a step's ``eps_rate``, ``targets`` or
    first trajectory point's ``positions`` (the shallowest first; repeats searched without
    recursion); None if it says nothing (the parser then reports what is wrong)."""
    pending = [data]
    while pending:
        items = pending.pop(0)
        if isinstance(items, (str, bytes)) or not isinstance(items, Sequence):
            continue
        for item in items:
            if not isinstance(item, Mapping):
                continue
            n = _step_width(item)
            if n is not None:
                return n
            if "steps" in item:
                pending.append(item["steps"])
    return None


def _step_width(item: Mapping[object, object]) -> int | None:
    for key in ("eps_rate", "targets"):
        value = item.get(key)
        if isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
            return len(value)
    trajectory = item.get("trajectory")
    points = trajectory.get("points") if isinstance(trajectory, Mapping) else None
    if isinstance(points, Sequence) and points and isinstance(points[0], Mapping):
        positions = points[0].get("positions")
        if isinstance(positions, Sequence) and not isinstance(positions, (str, bytes)):
            return len(positions)
    return None


def parse_schedule(data: object, segments: int, field: str = "schedule",
                   eps0: Sequence[float] | None = None) -> Schedule:
    """Build a Schedule from the ``schedule:`` list of a schedule file.

    Each entry is one of ``{duration: s, eps_rate: [...]}``, ``{repeat: n, steps: [...]}``,
    ``{targets: [...], eps_rate_limit: r}`` (optionally ``duration: s``) or
    ``{trajectory: {points: [{time_from_start: t, positions: [...]}, ...]}}``; the last two
    are turned into exact constant-rate steps (``commands``), from the eps the schedule has
    reached there, starting at ``eps0`` (zeros by default). Repeats nest at most MAX_DEPTH.
    """
    eps = [0.0] * segments if eps0 is None else list(finite_vector("initial.eps", eps0, segments))
    items, _ = _parse_items(data, segments, field, eps, 0)
    return Schedule(segments, items)


def _parse_items(data: object, segments: int, field: str, eps: list[float],
                 depth: int) -> tuple[tuple[Item, ...], bool]:
    """The items of one list, and whether it holds a targets/trajectory step; moves ``eps``."""
    if not isinstance(data, Sequence) or isinstance(data, (str, bytes)):
        raise ModelError(field, "expected a list of steps")
    if not data:
        raise ModelError(field, "is empty")
    out: list[Item] = []
    commands = False
    for i, d in enumerate(data):
        items, command = _parse_item(d, segments, f"{field}[{i}]", eps, depth)
        out.extend(items)
        commands |= command
    return tuple(out), commands


def _keys(field: str, data: Mapping[object, object]) -> set[str]:
    keys = set()
    for k in data:
        if not isinstance(k, str):
            raise ModelError(field, f"keys must be names, got {k!r}")
        keys.add(k)
    return keys


def _parse_item(data: object, segments: int, field: str, eps: list[float],
                depth: int) -> tuple[list[Item], bool]:
    if not isinstance(data, Mapping):
        raise ModelError(field, f"expected a mapping, got {data!r}")
    keys = _keys(field, data)
    if keys == {"repeat", "steps"}:
        count = data["repeat"]
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ModelError(f"{field}.repeat", f"expected a whole number >= 0, got {count!r}")
        if depth >= MAX_DEPTH:
            raise ModelError(field, f"repeats nested more than {MAX_DEPTH} deep")
        start = list(eps)
        body, command = _parse_items(data["steps"], segments, f"{field}.steps", eps, depth + 1)
        delta = [b - a for a, b in zip(start, eps)]
        if command and count > 1 and any(
                abs(d) > 1e-12 * (1.0 + abs(a)) for d, a in zip(delta, start)):
            raise ModelError(field, "a targets or trajectory step inside a repeat needs the "
                                    "repeated steps to bring eps back to where they started")
        eps[:] = [a + count * d for a, d in zip(start, delta)]
        return [Repeat(count, body)], command
    if keys == {"duration", "eps_rate"}:
        duration = finite_number(f"{field}.duration", data["duration"])
        if duration < 0.0:
            raise ModelError(f"{field}.duration", f"must be >= 0, got {duration!r}")
        rate = finite_vector(f"{field}.eps_rate", data["eps_rate"], segments)
        steps: list[Item] = [Step(duration, rate)]
    elif keys in ({"targets", "eps_rate_limit"}, {"targets", "eps_rate_limit", "duration"}):
        steps = list(commands.target_steps(eps, data["targets"], data["eps_rate_limit"],
                                           data.get("duration"), f"{field}.targets"))
    elif keys == {"trajectory"}:
        points = commands.parse_points(data["trajectory"], segments, f"{field}.trajectory")
        steps = list(commands.trajectory_steps(eps, points, field=f"{field}.trajectory"))
    else:
        raise ModelError(field, "expected keys {duration, eps_rate}, {repeat, steps}, "
                                "{targets, eps_rate_limit[, duration]} or {trajectory}, "
                                f"got {sorted(keys)}")
    for step in steps:
        assert isinstance(step, Step)
        for i, r in enumerate(step.eps_rate):
            eps[i] += r * step.duration
    return steps, keys != {"duration", "eps_rate"}
