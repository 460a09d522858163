"""A FollowJointTrajectory goal (``control_msgs/action/FollowJointTrajectory``) as the joint
trajectory controller runs one: validated with its error codes, driven by the same exact
trajectory machinery as ``actuation/joint_trajectory`` (``drives.trajectory``), and checked at
every tick against its path tolerances, then its goal tolerances within goal_time_tolerance.
No ROS import: the node reads the goal into a ``GoalRequest`` and copies ``Feedback`` and the
outcome back into messages.

The drive follows the interpolation exactly, so a tolerance can only be violated when
something else moved eps: a command on another topic (actuation/*, joint_commands) that took
over, which every error string names. A trajectory that would need more than max_eps_rate is
refused at the start (INVALID_GOAL) rather than followed late.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from ..dialect import segment_names
from ..model import ModelError
from ..timebase import seconds, to_ns
from .control import Outcome
from .drives import StepsDrive, trajectory

# control_msgs/action/FollowJointTrajectory Result codes
SUCCESSFUL, INVALID_GOAL, INVALID_JOINTS, OLD_HEADER_TIMESTAMP = 0, -1, -2, -3
PATH_TOLERANCE_VIOLATED, GOAL_TOLERANCE_VIOLATED = -4, -5
#: The joint trajectory controller's default tolerances: path and goal positions unchecked,
#: the velocity at the goal within stopped_velocity_tolerance, no extra time.
STOPPED_VELOCITY_TOLERANCE = 0.01
#: A tolerance of -1 erases the default (no limit); 0 keeps it (JointTolerance.msg).
ERASE = -1.0
#: Most points a goal may have (a bound before anything is built from it).
MAX_POINTS = 100_000

#: A point as the node reads it: (time_from_start ns, positions, velocities, accelerations,
#: effort).
GoalPoint = tuple[int, Sequence[float], Sequence[float], Sequence[float], Sequence[float]]
#: A JointTolerance: (name, position, velocity, acceleration).
JointTolerance = tuple[str, float, float, float]


class GoalError(Exception):
    """A goal that cannot be followed: its result code and why (one line)."""

    def __init__(self, code: int, text: str) -> None:
        super().__init__(text)
        self.code = code
        self.text = text


@dataclass(frozen=True)
class GoalRequest:
    """The fields of a FollowJointTrajectory goal, as plain values."""

    joint_names: tuple[str, ...]
    points: tuple[GoalPoint, ...]
    stamp_ns: int = 0  # trajectory.header.stamp; 0 = now
    path_tolerance: tuple[JointTolerance, ...] = ()
    goal_tolerance: tuple[JointTolerance, ...] = ()
    goal_time_tolerance_ns: int = 0
    multi_dof: str = ""  # what multi-DOF part the goal has (there are no such joints here)


@dataclass
class Tolerance:
    """Per joint; 0 = not checked (as in the joint trajectory controller)."""

    position: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0

    def violated(self, dp: float, dv: float) -> str:
        """What is out of tolerance ('' if nothing): position, then velocity."""
        if self.position > 0.0 and not abs(dp) <= self.position:
            return f"position error {dp:.6g} beyond {self.position:g}"
        if self.velocity > 0.0 and not abs(dv) <= self.velocity:
            return f"velocity error {dv:.6g} beyond {self.velocity:g}"
        return ""  # accelerations: 0 between knots on both sides, never violated


class Feedback(NamedTuple):
    """The feedback of one tick: desired, actual and error (desired - actual) of every joint,
    positions and velocities (the rate from the tick's end on)."""

    stamp_ns: int
    time_from_start_ns: int
    desired: tuple[list[float], list[float]]
    actual: tuple[list[float], list[float]]
    error: tuple[list[float], list[float]]


def _resolve(default: float, value: float, where: str) -> float:
    if not math.isfinite(value):
        raise GoalError(INVALID_GOAL, f"{where}: must be finite, got {value!r}")
    if value > 0.0:
        return value
    if abs(value - ERASE) < 1.2e-7:  # the controller compares with float epsilon
        return 0.0
    if value < 0.0:
        raise GoalError(INVALID_GOAL, f"{where}: {value:g} (a tolerance is > 0, 0 for the "
                                      "default or -1 for none)")
    return default


@dataclass
class TrajectoryGoal:
    """An accepted goal: its drive, its interpolation, its tolerances and its progress."""

    goal_id: str
    drive: StepsDrive
    start_ns: int  # node time of the interpolation's time 0 (the last tick at acceptance)
    origin_ns: int  # header.stamp, or start_ns when it was 0 (feedback time_from_start)
    end_ns: int  # node time of the last point
    eps0: tuple[float, ...]
    path: list[Tolerance]
    goal: list[Tolerance]
    goal_time_ns: int
    overridden: str = ""  # which command took eps over, and when
    knot_times: list[float] = field(default_factory=list)

    @classmethod
    def accept(cls, goal_id: str, req: GoalRequest, eps: Sequence[float], now_ns: int,
               max_rate: float) -> TrajectoryGoal:
        """Validate ``req`` against a crawler at ``eps`` at node time ``now_ns``; GoalError
        with the controller's code otherwise."""
        n = len(eps)
        names = segment_names(n)
        if req.multi_dof:
            raise GoalError(INVALID_JOINTS, f"{req.multi_dof}: this crawler has no multi-DOF "
                                            "joints")
        if not req.joint_names:
            raise GoalError(INVALID_JOINTS, "no joint names")
        for name in req.joint_names:
            if name not in names:
                raise GoalError(INVALID_JOINTS, f"unknown joint {name[:40]!r} (joints: "
                                                f"segment_1..segment_{n})")
        if len(set(req.joint_names)) != len(req.joint_names):
            raise GoalError(INVALID_JOINTS, "a joint is named twice")
        if not req.points:
            raise GoalError(INVALID_GOAL, "empty trajectory: no points")
        if len(req.points) > MAX_POINTS:
            raise GoalError(INVALID_GOAL, f"{len(req.points)} points: at most {MAX_POINTS}")
        ends = req.stamp_ns + req.points[-1][0]
        if req.stamp_ns != 0 and ends < now_ns:
            raise GoalError(OLD_HEADER_TIMESTAMP,
                            f"the trajectory ends at t={seconds(ends):.9g} s, before now "
                            f"(t={seconds(now_ns):.9g} s)")
        for k, point in enumerate(req.points):
            if point[4]:
                raise GoalError(INVALID_GOAL, f"points[{k}].effort: effort is not a command "
                                              "interface here (positions only)")
        for name, v in zip(req.joint_names, req.points[-1][2]):
            if abs(v) > 1.2e-7:
                raise GoalError(INVALID_GOAL, f"the last point's velocity of {name} is "
                                              f"{v:g}, not 0")
        try:
            drive = trajectory(req.joint_names, [p[:4] for p in req.points], req.stamp_ns,
                               now_ns, eps, max_rate)
        except ModelError as e:
            raise GoalError(INVALID_GOAL, str(e)) from None
        index = {name: i for i, name in enumerate(names)}
        path = [Tolerance() for _ in range(n)]
        goal = [Tolerance(velocity=STOPPED_VELOCITY_TOLERANCE) for _ in range(n)]
        for label, given, into in (("path_tolerance", req.path_tolerance, path),
                                   ("goal_tolerance", req.goal_tolerance, goal)):
            for name, pos, vel, acc in given:
                if name not in index:
                    raise GoalError(INVALID_JOINTS, f"{label}: unknown joint {name[:40]!r}")
                t = into[index[name]]
                t.position = _resolve(t.position, pos, f"{label} {name} position")
                t.velocity = _resolve(t.velocity, vel, f"{label} {name} velocity")
                t.acceleration = _resolve(t.acceleration, acc, f"{label} {name} acceleration")
        goal_time = _resolve(0.0, seconds(req.goal_time_tolerance_ns), "goal_time_tolerance")
        origin = req.stamp_ns if req.stamp_ns > 0 else now_ns
        return cls(goal_id, drive, now_ns, origin, origin + req.points[-1][0], tuple(eps),
                   path, goal, to_ns(goal_time), knot_times=[t for t, _ in drive.knots])

    def desired(self, ns: int) -> tuple[list[float], list[float]]:
        """Position and velocity (from ``ns`` on) of the interpolation at node time ``ns``."""
        tau = seconds(ns - self.start_ns)
        knots = self.drive.knots
        times = self.knot_times
        k = bisect.bisect_right(times, tau)
        if k >= len(knots):
            return list(knots[-1][1]), [0.0] * len(self.eps0)
        t1, p1 = knots[k]
        t0, p0 = knots[k - 1] if k > 0 else (0.0, self.eps0)
        span = t1 - t0
        if span <= 0.0:
            return list(p1), [0.0] * len(p1)
        f = (tau - t0) / span
        return ([a + (b - a) * f for a, b in zip(p0, p1)],
                [(b - a) / span for a, b in zip(p0, p1)])

    def taken_over(self, source: str, stamp_ns: int) -> None:
        """Another command now drives eps (said in every later error string)."""
        if not self.overridden:
            self.overridden = f"{source} took eps over at t={seconds(stamp_ns):.9g} s"

    def check(self, stamp_ns: int, eps: Sequence[float], rate: Sequence[float]
              ) -> tuple[Feedback, Outcome | None]:
        """The feedback at a tick ending at ``stamp_ns`` (eps, and the rate from then on),
        and the goal's outcome if it ends there."""
        dp, dv = self.desired(stamp_ns)
        ep = [d - a for d, a in zip(dp, eps)]
        ev = [d - a for d, a in zip(dv, rate)]
        fb = Feedback(stamp_ns, stamp_ns - self.origin_ns, (dp, dv), (list(eps), list(rate)),
                      (ep, ev))
        why = f" ({self.overridden})" if self.overridden else ""
        at = f"t={seconds(stamp_ns):.9g} s"
        if stamp_ns < self.end_ns:
            for i, tol in enumerate(self.path):
                bad = tol.violated(ep[i], ev[i])
                if bad:
                    return fb, Outcome(PATH_TOLERANCE_VIOLATED, f"path tolerance violated: "
                                                                f"segment_{i + 1} {bad} at "
                                                                f"{at}{why}")
            return fb, None
        worst = next(((i, bad) for i, tol in enumerate(self.goal)
                      if (bad := tol.violated(ep[i], ev[i]))), None)
        if worst is None:
            return fb, Outcome(SUCCESSFUL, f"goal reached at {at}{why}")
        late = stamp_ns - self.end_ns
        if self.goal_time_ns == 0 or late > self.goal_time_ns:
            i, bad = worst
            return fb, Outcome(GOAL_TOLERANCE_VIOLATED,
                               f"goal tolerance violated: segment_{i + 1} {bad} at {at}, "
                               f"{seconds(late):.9g} s after the last point (goal_time_"
                               f"tolerance {seconds(self.goal_time_ns):g} s){why}")
        return fb, None
