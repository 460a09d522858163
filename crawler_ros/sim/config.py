"""The simulator's configuration: the SIM table's checked values, plus the rules that tie
several parameters together, and the validation of commands. No ROS import."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

from ..dialect import segment_names
from ..model import CrawlerParams, ModelError, initial_state
from ..oneline import cut
from ..parameters import ConfigError
from ..tables import SIM
from ..timebase import period_ns

#: Largest serialised command a subscription accepts beyond 8 bytes per value (header,
#: layout, joint names): checked on the raw bytes before anything is deserialised.
COMMAND_SLACK_BYTES = 64 * 1024
#: Largest serialised joint trajectory accepted (about 30k points of two segments).
TRAJECTORY_BYTES = 1 << 20


@dataclass(frozen=True)
class SimConfig:
    """A validated parameter set of the simulator."""

    params: CrawlerParams
    initial_eps: tuple[float, ...] | None
    initial_legs: tuple[float, ...] | None
    rate: float
    command_timeout: float
    max_eps_rate: float
    eps_rate_limit: float
    clock_mode: str
    real_time_factor: float
    lockstep_timeout: float
    frame_id: str
    publish_every: int
    marker_rate: float
    start_paused: bool
    ros2_control: bool = False

    @classmethod
    def from_values(cls, values: Mapping[str, object]) -> SimConfig:
        """Validate a parameter set (missing names at their defaults); ConfigError or
        ModelError names the first bad one. ``use_sim_time`` is refused in wall mode."""
        v = SIM.check(values)
        if values.get("use_sim_time") is True and v["clock_mode"] == "wall":
            raise ConfigError("use_sim_time", "clock_mode wall runs on wall time: use "
                                              "clock_mode:=sim (or lockstep) for simulated time")
        k, length = v.numbers("stiffness"), v.numbers("rest_length")
        if len(k) != len(length):
            raise ConfigError("stiffness", f"stiffness and rest_length need one value per "
                                           f"segment each: got {len(k)} and {len(length)}")
        params = CrawlerParams(k, length, v.numbers("friction_forward"),
                               v.numbers("friction_backward"))
        n = params.segments
        eps = tuple(v.numbers("initial_eps"))
        legs = tuple(v.numbers("initial_legs"))
        if eps and len(eps) != n:
            raise ConfigError("initial_eps", f"expected {n} values (or none), got {len(eps)}")
        if legs and len(legs) != n + 1:
            raise ConfigError("initial_legs",
                              f"expected {n + 1} values (or none), got {len(legs)}")
        try:
            initial_state(params, eps or None, legs or None)
        except ModelError as e:
            raise ConfigError("initial_legs" if legs else "initial_eps", e.reason) from None
        limit, top = v.number("eps_rate_limit"), v.number("max_eps_rate")
        if limit > top:
            raise ConfigError("eps_rate_limit", f"must be <= max_eps_rate {top:g}, "
                                                f"got {limit:g}")
        if not v.text("frame_id"):
            raise ConfigError("frame_id", "must not be empty")
        return cls(
            params=params, initial_eps=eps or None, initial_legs=legs or None,
            rate=v.number("rate"), command_timeout=v.number("command_timeout"),
            max_eps_rate=top, eps_rate_limit=limit, clock_mode=v.text("clock_mode"),
            real_time_factor=v.number("real_time_factor"),
            lockstep_timeout=v.number("lockstep_timeout"), frame_id=v.text("frame_id"),
            publish_every=v.integer("publish_every"), marker_rate=v.number("marker_rate"),
            start_paused=v.flag("start_paused"), ros2_control=v.flag("ros2_control"))

    @property
    def segments(self) -> int:
        """N."""
        return self.params.segments

    @cached_property
    def period_ns(self) -> int:
        """The tick of the sim modes in integer nanoseconds (stamps are exact multiples)."""
        return period_ns(self.rate)

    @cached_property
    def marker_ns(self) -> int:
        """Wall nanoseconds between marker messages (0: every published tick)."""
        return period_ns(self.marker_rate) if self.marker_rate > 0.0 else 0

    @cached_property
    def pace_ns(self) -> int:
        """Wall nanoseconds between ticks (0: as fast as possible)."""
        if self.clock_mode == "wall":
            return self.period_ns
        if self.real_time_factor == 0.0:
            return 0
        return period_ns(self.rate * self.real_time_factor)

    def command_bytes(self, kind: str) -> int:
        """The largest serialised command of type ``kind`` accepted: N doubles and a slack
        for an array (COMMAND_SLACK_BYTES), TRAJECTORY_BYTES for a trajectory."""
        if kind == "JointTrajectory":
            return max(TRAJECTORY_BYTES, COMMAND_SLACK_BYTES + 64 * self.segments)
        if kind == "JointState":  # names and three arrays
            return COMMAND_SLACK_BYTES + 64 * self.segments
        return COMMAND_SLACK_BYTES + 8 * self.segments

    def check_rate(self, data: Sequence[float]) -> tuple[float, ...]:
        """Validate an ``actuation/eps_rate`` command; ModelError with the reason."""
        values = self._numbers("eps_rate", data)
        for i, x in enumerate(values):
            if abs(x) > self.max_eps_rate:
                raise ModelError(f"eps_rate[{i}]",
                                 f"|{x:g}| exceeds max_eps_rate {self.max_eps_rate:g}")
        return values

    def check_target(self, data: Sequence[float]) -> tuple[float, ...]:
        """Validate an ``actuation/eps`` target; ModelError with the reason."""
        return self._numbers("eps", data)

    def check_joint_command(self, names: Sequence[str], positions: Sequence[float],
                            velocities: Sequence[float], efforts: Sequence[float],
                            eps: Sequence[float]
                            ) -> tuple[tuple[float, ...] | None, tuple[float, ...]]:
        """Validate a ``joint_commands`` JointState: (targets, None-rate) when it has
        positions (joints not named keep their eps; velocities, if given, are checked and
        not used: eps moves at eps_rate_limit), else (None, rates) from velocities (joints not
        named at 0). Effort is no command here. ModelError with the reason."""
        n = self.segments
        index = {name: i for i, name in enumerate(segment_names(n))}
        if not names:
            raise ModelError("joint_commands.name", "empty")
        for name in names:
            if name not in index:
                raise ModelError("joint_commands.name", f"unknown joint {cut(name, 40)!r} "
                                                        f"(expected segment_1..segment_{n})")
        if len(set(names)) != len(names):
            raise ModelError("joint_commands.name", "a joint is named twice")
        if efforts:
            raise ModelError("joint_commands.effort", "effort is not a command here "
                                                      "(position, or velocity alone)")
        if not positions and not velocities:
            raise ModelError("joint_commands", "neither positions nor velocities")
        for label, values in (("position", positions), ("velocity", velocities)):
            if values and len(values) != len(names):
                raise ModelError(f"joint_commands.{label}", f"expected {len(names)} values "
                                                            f"(one per name), got {len(values)}")
            for name, x in zip(names, values):
                if not math.isfinite(x):
                    raise ModelError(f"joint_commands.{label}", f"{name}: must be finite, "
                                                                f"got {x!r}")
        for name, v in zip(names, velocities):
            if abs(v) > self.max_eps_rate:
                raise ModelError("joint_commands.velocity", f"{name}: |{v:g}| exceeds "
                                                            f"max_eps_rate {self.max_eps_rate:g}")
        if positions:
            goal = list(eps)
            for name, x in zip(names, positions):
                goal[index[name]] = float(x)
            return tuple(goal), ()
        rate = [0.0] * n
        for name, v in zip(names, velocities):
            rate[index[name]] = float(v)
        return None, tuple(rate)

    def _numbers(self, what: str, data: Sequence[float]) -> tuple[float, ...]:
        n = self.segments
        if len(data) != n:
            raise ModelError(what, f"expected {n} values, got {len(data)}")
        values = tuple(float(x) for x in data)
        for i, x in enumerate(values):
            if not math.isfinite(x):
                raise ModelError(f"{what}[{i}]", f"must be finite, got {x!r}")
        return values
