"""What drives eps over a tick: a rate, a target, or a trajectory. No ROS import.

Each drive cuts the tick ``[start_ns, end_ns]`` into pieces of constant rate; the model is
rate independent and exact for constant rates, so a target reached inside a tick, or a knot
of a trajectory, lands exactly where it should (to round-off).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..dialect import NS, segment_names
from ..model import ModelError

#: A piece of a tick: the rate, and how long it is held (seconds).
Piece = tuple[tuple[float, ...], float]

#: |eps - target| below this counts as arrived (round-off of rate * time).
ARRIVED = 1e-13


@dataclass(frozen=True)
class RateDrive:
    """``actuation/eps_rate``: a rate held until replaced (the watchdog may zero it)."""

    rate: tuple[float, ...]
    kind = "rate"

    def pieces(self, start_ns: int, end_ns: int, eps: Sequence[float]) -> list[Piece]:
        """The whole tick at the rate."""
        return [(self.rate, (end_ns - start_ns) / NS)]


@dataclass(frozen=True)
class TargetDrive:
    """``actuation/eps``: every eps_i moves toward its target at ``limit`` (1/s), then holds."""

    target: tuple[float, ...]
    limit: float
    kind = "target"

    def pieces(self, start_ns: int, end_ns: int, eps: Sequence[float]) -> list[Piece]:
        """Full speed toward each target, segment by segment until it arrives."""
        dt = (end_ns - start_ns) / NS
        left = [t - e for t, e in zip(self.target, eps)]
        arrive = [abs(d) / self.limit if abs(d) > ARRIVED * (1.0 + abs(t)) else 0.0
                  for d, t in zip(left, self.target)]
        out: list[Piece] = []
        at = 0.0
        for cut in sorted({a for a in arrive if 0.0 < a < dt} | {dt}):
            rate = tuple(math.copysign(self.limit, d) if a > at else 0.0
                         for d, a in zip(left, arrive))
            if cut > at:
                out.append((rate, cut - at))
            at = cut
        return out


@dataclass(frozen=True)
class TrajectoryDrive:
    """``actuation/joint_trajectory``: eps follows the piecewise-linear interpolation of knots
    ``(time_ns, eps)`` (absolute node time, the first knot is where eps was when it came)."""

    times: tuple[int, ...]
    knots: tuple[tuple[float, ...], ...]
    kind = "trajectory"

    def rate_at(self, k: int) -> tuple[float, ...]:
        """The rate between knots k and k + 1."""
        span = (self.times[k + 1] - self.times[k]) / NS
        return tuple((b - a) / span for a, b in zip(self.knots[k], self.knots[k + 1]))

    def pieces(self, start_ns: int, end_ns: int, eps: Sequence[float]) -> list[Piece]:
        """The knot segments the tick overlaps, then holding still after the last knot."""
        out: list[Piece] = []
        zero = (0.0,) * len(eps)
        t = start_ns
        times = self.times
        for k in range(len(times) - 1):
            lo, hi = max(times[k], t), min(times[k + 1], end_ns)
            if hi > lo:
                out.append((self.rate_at(k), (hi - lo) / NS))
                t = hi
        if end_ns > t:
            out.append((zero, (end_ns - t) / NS))
        return out

    @property
    def end_ns(self) -> int:
        """When the last knot is reached."""
        return self.times[-1]


def trajectory(names: Sequence[str], points: Sequence[tuple[int, Sequence[float],
               Sequence[float], Sequence[float]]], start_ns: int, now_ns: int,
               eps: Sequence[float], max_rate: float) -> TrajectoryDrive:
    """Validate a joint trajectory and build its drive; ModelError with the reason.

    ``points`` are ``(time_from_start_ns, positions, velocities, accelerations)``; times
    are relative to ``start_ns`` (the header stamp; 0 = ``now_ns``). Joints not named keep
    their eps. Velocities and accelerations, when given, must agree with the linear
    interpolation (velocity = the slope before or after the point, acceleration 0).
    """
    n = len(eps)
    known = segment_names(n)
    index = {name: i for i, name in enumerate(known)}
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
    base = start_ns if start_ns > 0 else now_ns
    times = [now_ns]
    knots = [tuple(eps)]
    for k, (t_ns, pos, vel, acc) in enumerate(points):
        where = f"points[{k}]"
        if t_ns < 0:
            raise ModelError(f"{where}.time_from_start", "negative")
        at = base + t_ns
        if at <= times[-1]:
            raise ModelError(f"{where}.time_from_start",
                             "not after the previous point (or not after now: eps cannot "
                             "jump)" if k == 0 or at <= now_ns else "times not increasing")
        if len(pos) != len(names):
            raise ModelError(f"{where}.positions", f"expected {len(names)} values, "
                                                   f"got {len(pos)}")
        for label, values in (("velocities", vel), ("accelerations", acc)):
            if len(values) not in (0, len(names)):
                raise ModelError(f"{where}.{label}", f"expected 0 or {len(names)} values, "
                                                     f"got {len(values)}")
        knot = list(knots[-1])
        for name, x in zip(names, pos):
            if not math.isfinite(x):
                raise ModelError(f"{where}.positions", f"must be finite, got {x!r}")
            knot[index[name]] = float(x)
        times.append(at)
        knots.append(tuple(knot))
    drive = TrajectoryDrive(tuple(times), tuple(knots))
    slopes = [drive.rate_at(k) for k in range(len(times) - 1)]
    for k, rate in enumerate(slopes):
        worst = max(abs(r) for r in rate)
        if worst > max_rate:
            raise ModelError(f"points[{k}]", f"needs |eps rate| {worst:g} above max_eps_rate "
                                             f"{max_rate:g}")
    zero = (0.0,) * n
    for k, (_t, _pos, vel, acc) in enumerate(points):
        before, after = slopes[k], slopes[k + 1] if k + 1 < len(slopes) else zero
        if vel:
            for name, v in zip(names, vel):
                i = index[name]
                if not any(_close(v, s[i]) for s in (before, after)):
                    raise ModelError(f"points[{k}].velocities",
                                     f"{name}: {v:g} is not the slope of the linear "
                                     f"interpolation ({before[i]:g} before, {after[i]:g} after)")
        if acc and any(not _close(a, 0.0) for a in acc):
            raise ModelError(f"points[{k}].accelerations",
                             "must be 0 (the interpolation is linear)")
    return drive


def _close(a: float, b: float) -> bool:
    return math.isfinite(a) and abs(a - b) <= 1e-9 * max(1.0, abs(b))
