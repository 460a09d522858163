"""Position commands as schedules: targets and trajectories turned into exact constant-rate steps.

The model is rate-independent, so driving ``eps`` toward targets at a rate limit, or along a
piecewise-linear trajectory, is exactly a sequence of constant-rate ``Step``s whose ends fall
on the arrival times and the trajectory's points. These pure functions are the one place that
conversion is made: schedule files (``targets:`` and ``trajectory:`` steps) and the simulator
node's ``actuation/eps`` and ``actuation/joint_trajectory`` commands both use them. Each
raises ModelError with the reason on bad input.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from .params import ModelError, finite_number, finite_vector
from .steps import Step

#: A trajectory point: (time from start in seconds, eps_1..eps_N).
Point = tuple[float, Sequence[float]]


def _positive(field: str, value: object) -> float:
    x = finite_number(field, value)
    if x <= 0.0:
        raise ModelError(field, f"must be > 0, got {x!r}")
    return x


def target_steps(eps_now: Sequence[float], targets: Sequence[float], rate_limit: float,
                 duration: float | None = None, field: str = "targets") -> list[Step]:
    """Steps that drive each ``eps_i`` from ``eps_now`` to ``targets[i]`` at ``rate_limit``.

    Every segment moves at ``+-rate_limit`` (1/s) until it arrives, then holds; a step ends
    at each arrival time, so the motion is exact. Without ``duration`` the steps end when the
    last segment arrives; with it they last exactly ``duration`` seconds (holding after the
    arrivals, or stopping short of targets not yet reached).
    """
    eps = finite_vector(f"{field}.eps", eps_now)
    goal = finite_vector(field, targets, len(eps))
    rate = _positive(f"{field}.eps_rate_limit", rate_limit)
    total = None
    if duration is not None:
        total = finite_number(f"{field}.duration", duration)
        if total < 0.0:
            raise ModelError(f"{field}.duration", f"must be >= 0, got {total!r}")
    arrival = [abs(g - e) / rate for e, g in zip(eps, goal)]
    if not all(map(math.isfinite, arrival)):
        raise ModelError(field, f"the distance to the targets overflows at rate {rate!r}")
    steps: list[Step] = []
    t = 0.0
    for stop in sorted(set(a for a in arrival if a > 0.0)):
        end = stop if total is None else min(stop, total)
        if end > t:
            rates = tuple(math.copysign(rate, g - e) if a >= stop else 0.0
                          for e, g, a in zip(eps, goal, arrival))
            steps.append(Step(end - t, rates))
            t = end
        if total is not None and t >= total:
            break
    if total is not None and total > t:
        steps.append(Step(total - t, (0.0,) * len(eps)))
    return steps


def trajectory_steps(eps_now: Sequence[float], points: Sequence[Point],
                     max_rate: float | None = None, field: str = "trajectory") -> list[Step]:
    """Steps that make ``eps`` follow the piecewise-linear interpolation of ``points``.

    ``points`` are ``(time_from_start, positions)`` with times finite, >= 0 and increasing.
    The trajectory starts from ``eps_now`` at time 0, unless the first point is at time 0, in
    which case it must be ``eps_now`` (eps cannot jump). ``max_rate`` bounds ``|epsdot_i|``.
    """
    eps = finite_vector(f"{field}.eps", eps_now)
    n = len(eps)
    if isinstance(points, (str, bytes)) or not isinstance(points, Sequence) or not points:
        raise ModelError(f"{field}.points", "expected a non-empty list of points")
    limit = None if max_rate is None else _positive(f"{field}.max_rate", max_rate)
    steps: list[Step] = []
    t_prev, p_prev = 0.0, eps
    for k, point in enumerate(points):
        where = f"{field}.points[{k}]"
        if isinstance(point, (str, bytes)) or not isinstance(point, Sequence) or len(point) != 2:
            raise ModelError(where, "expected (time_from_start, positions)")
        t = finite_number(f"{where}.time_from_start", point[0])
        p = finite_vector(f"{where}.positions", point[1], n)
        if t < 0.0:
            raise ModelError(f"{where}.time_from_start", f"must be >= 0, got {t!r}")
        if k == 0 and t == 0.0:
            scale = 1.0 + max(map(abs, eps))
            if any(abs(a - b) > 1e-12 * scale for a, b in zip(p, eps)):
                raise ModelError(where, f"a point at time 0 must be the current eps {list(eps)} "
                                        f"(eps cannot jump), got {list(p)}")
            t_prev, p_prev = 0.0, p
            continue
        if t <= t_prev:
            raise ModelError(f"{where}.time_from_start",
                             f"times must increase: {t!r} after {t_prev!r}")
        span = t - t_prev
        rates = tuple((b - a) / span for a, b in zip(p_prev, p))
        if not all(map(math.isfinite, rates)):
            raise ModelError(where, "the rate to reach this point overflows")
        if limit is not None:
            worst = max(map(abs, rates))
            if worst > limit:
                raise ModelError(where, f"needs |eps_rate| {worst:.6g} > max_rate {limit:.6g}")
        steps.append(Step(span, rates))
        t_prev, p_prev = t, p
    return steps


def parse_points(data: object, segments: int, field: str = "trajectory") -> list[Point]:
    """The ``points:`` of a schedule file's ``trajectory:`` step, as ``(time, positions)``."""
    if not isinstance(data, Mapping):
        raise ModelError(field, f"expected a mapping with 'points', got {type(data).__name__}")
    keys = {str(k) for k in data}
    if keys != {"points"} or "points" not in data:
        raise ModelError(field, f"expected exactly the key 'points', got {sorted(keys)}")
    raw = data["points"]
    if isinstance(raw, (str, bytes)) or not isinstance(raw, Sequence) or not raw:
        raise ModelError(f"{field}.points", "expected a non-empty list of points")
    out: list[Point] = []
    for k, item in enumerate(raw):
        where = f"{field}.points[{k}]"
        if not isinstance(item, Mapping) or {str(x) for x in item} != {"time_from_start",
                                                                       "positions"}:
            raise ModelError(where, "expected {time_from_start, positions}")
        out.append((finite_number(f"{where}.time_from_start", item["time_from_start"]),
                    finite_vector(f"{where}.positions", item["positions"], segments)))
    return out
