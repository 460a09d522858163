"""What drives eps over a tick: a rate, or a timeline of constant-rate steps (a target or a
trajectory, converted by ``crawler_ros.model.commands``). No ROS import.

Each drive cuts the tick ``[start_ns, end_ns]`` into pieces of constant rate; the model is
rate independent and exact for constant rates, so a target reached inside a tick, or a knot
of a trajectory, lands exactly where it should (to round-off).
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from ..dialect import segment_names
from ..model import ModelError, Step
from ..model.commands import target_steps, trajectory_steps
from ..timebase import seconds

#: A piece of a tick: the rate, and how long it is held (seconds).
Piece = tuple[tuple[float, ...], float]


@dataclass(frozen=True)
class RateDrive:
    """``actuation/eps_rate``: a rate held until replaced (the watchdog may zero it)."""

    rate: tuple[float, ...]
    kind = "rate"

    def pieces(self, start_ns: int, end_ns: int, eps: Sequence[float]) -> list[Piece]:
        """The whole tick at the rate."""
        return [(self.rate, seconds(end_ns - start_ns))]

    def rate_at(self, ns: int) -> tuple[float, ...]:
        """The rate applied from node time ``ns`` on."""
        return self.rate


@dataclass(frozen=True)
class StepsDrive:
    """Constant-rate steps from node time ``start_ns`` on, then holding still."""

    start_ns: int
    steps: tuple[Step, ...]
    kind: str
    #: the interpolation's knots (seconds after start_ns, all N positions): trajectories only
    knots: tuple[tuple[float, tuple[float, ...]], ...] = ()
    ends: tuple[float, ...] = field(init=False, repr=False)  # seconds after start_ns

    def __post_init__(self) -> None:
        object.__setattr__(self, "ends", tuple(itertools.accumulate(
            s.duration for s in self.steps)))

    def pieces(self, start_ns: int, end_ns: int, eps: Sequence[float]) -> list[Piece]:
        """The steps the tick overlaps, cut at the tick's ends."""
        t, end = seconds(start_ns - self.start_ns), seconds(end_ns - self.start_ns)
        out: list[Piece] = []
        k = bisect.bisect_right(self.ends, t)
        while k < len(self.steps) and t < end:
            hi = min(self.ends[k], end)
            if hi > t:
                out.append((self.steps[k].eps_rate, hi - t))
                t = hi
            k += 1
        if end > t:
            out.append(((0.0,) * len(eps), end - t))
        return out

    def rate_at(self, ns: int) -> tuple[float, ...]:
        """The rate applied from node time ``ns`` on (right-continuous: at the end of a step,
        the next one's; after the last, zero)."""
        k = bisect.bisect_right(self.ends, seconds(ns - self.start_ns))
        if k < len(self.steps):
            return self.steps[k].eps_rate
        return (0.0,) * (len(self.steps[0].eps_rate) if self.steps else 0)


def target(eps: Sequence[float], goal: Sequence[float], limit: float,
           now_ns: int) -> StepsDrive:
    """``actuation/eps``: each eps_i to its target at ``limit`` (1/s), then hold."""
    return StepsDrive(now_ns, tuple(target_steps(eps, goal, limit, field="eps")), "target")


def trajectory(names: Sequence[str], points: Sequence[tuple[int, Sequence[float],
               Sequence[float], Sequence[float]]], stamp_ns: int, now_ns: int,
               eps: Sequence[float], max_rate: float) -> StepsDrive:
    """``actuation/joint_trajectory`` -> its drive; ModelError with the reason.

    ``points`` are ``(time_from_start_ns, positions, velocities, accelerations)``, times
    after ``stamp_ns`` (0 = ``now_ns``). Joints not named keep their eps. Velocities and
    accelerations, when given, must agree with the linear interpolation (velocity = the
    slope before or after the point, acceleration 0).
    """
    n = len(eps)
    index = {name: i for i, name in enumerate(segment_names(n))}
    if not names:
        raise ModelError("joint_names", "empty")
    if len(set(names)) != len(names):
        raise ModelError("joint_names", "a joint is named twice")
    for name in names:
        if name not in index:
            raise ModelError("joint_names", f"unknown joint {name[:40]!r} (expected "
                                            f"segment_1..segment_{n})")
    if not points:
        raise ModelError("points", "no points")
    shift = seconds(stamp_ns - now_ns) if stamp_ns > 0 else 0.0
    knots: list[tuple[float, list[float]]] = []
    last = None
    for k, (t_ns, pos, vel, acc) in enumerate(points):
        where = f"points[{k}]"
        if t_ns < 0:
            raise ModelError(f"{where}.time_from_start", "negative")
        if last is not None and t_ns <= last:
            raise ModelError(f"{where}.time_from_start", "times must increase")
        last = t_ns
        for label, values in (("positions", pos), ("velocities", vel),
                              ("accelerations", acc)):
            if len(values) not in ((len(names),) if label == "positions" else (0, len(names))):
                raise ModelError(f"{where}.{label}", f"expected {len(names)} values, got "
                                                     f"{len(values)}")
        knot = list(knots[-1][1] if knots else eps)
        for name, x in zip(names, pos):
            knot[index[name]] = float(x)
        knots.append((shift + seconds(t_ns), knot))
    # points already past (a stamp before now) are skipped, as the joint trajectory
    # controller does: eps goes from where it is to the first point still ahead
    keep = [i for i, (t, _p) in enumerate(knots) if t >= 0.0]
    if not keep:
        raise ModelError("points", "every point is in the past (header.stamp + "
                                   "time_from_start is before now)")
    steps = trajectory_steps(eps, [knots[i] for i in keep], max_rate)
    offset = 1 if knots[keep[0]][0] == 0.0 else 0  # a point at time 0 makes no step
    zero = (0.0,) * n

    def slope(j: int) -> tuple[float, ...]:  # the step that ends at kept point j
        return steps[j - offset].eps_rate if 0 <= j - offset < len(steps) else zero

    for j, k in enumerate(keep):
        _t, _pos, vel, acc = points[k]
        before, after = slope(j), slope(j + 1)
        for name, v in zip(names, vel):
            i = index[name]
            if not any(_close(v, s[i]) for s in (before, after)):
                raise ModelError(f"points[{k}].velocities",
                                 f"{name}: {v:g} is not the slope of the linear "
                                 f"interpolation ({before[i]:g} before, {after[i]:g} after)")
        if any(not _close(x, 0.0) for x in acc):
            raise ModelError(f"points[{k}].accelerations",
                             "must be 0 (the interpolation is linear)")
    kept = tuple((t, tuple(p)) for t, p in (knots[i] for i in keep))
    return StepsDrive(now_ns, tuple(steps), "trajectory", kept)


def _close(a: float, b: float) -> bool:
    return math.isfinite(a) and abs(a - b) <= 1e-9 * max(1.0, abs(b))
