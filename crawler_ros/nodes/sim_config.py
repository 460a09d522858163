"""The simulator's parameters as plain data: defaults, validation, conversion to the model.

No ROS import, so the rules are testable on their own; the node declares the same names
with descriptors and calls ``SimConfig.from_values`` from its set-parameters callback.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from ..model import Crawler, CrawlerParams, ModelError
from ..model.params import finite_number, finite_vector

CLOCK_MODES = ("wall", "sim", "lockstep")

#: name -> (default, description). Arrays are lists of doubles.
PARAMETERS: dict[str, tuple[object, str]] = {
    "stiffness": ([1.0, 1.0], "k_i, one per segment (N values, > 0)"),
    "rest_length": ([1.0, 1.0], "L_i, reference length of each segment (N values, > 0)"),
    "friction_forward": ([1.0], "F+: one value for all legs, or N+1 (> 0)"),
    "friction_backward": ([1.5], "F-: one value for all legs, or N+1 (> 0)"),
    "initial_eps": ([], "initial distortions eps_i (N values; empty = zeros)"),
    "initial_legs": ([], "initial absolute leg positions (N+1 values; empty = X_j)"),
    "rate": (100.0, "tick rate in Hz (> 0)"),
    "command_timeout": (0.5, "seconds without a valid command before the rates drop to 0 "
                             "(node clock; 0 disables)"),
    "max_eps_rate": (100.0, "commands with any |epsdot_i| above this are rejected (1/s)"),
    "clock_mode": ("wall", "wall: wall-clock ticks; sim: publish /clock, fixed 1/rate steps; "
                           "lockstep: sim plus one command per clock tick"),
    "real_time_factor": (1.0, "speed of sim and lockstep time; 0 = as fast as possible"),
    "lockstep_timeout": (1.0, "lockstep: wall seconds to wait for a command before going on "
                              "with the last rate"),
    "frame_id": ("world", "frame of the published states and markers"),
    "publish_every": (1, "publish the state every k-th tick (>= 1)"),
    "start_paused": (False, "start paused (resume with ~/pause false); in lockstep the "
                            "handshake begins at the resume"),
    "marker_rate": (20.0, "markers are published at most this often, in wall Hz "
                          "(0 = every published tick)"),
}

#: Parameters that cannot change while the node runs.
READ_ONLY = ("clock_mode", "start_paused")


@dataclass(frozen=True)
class SimConfig:
    """A validated parameter set of the simulator node."""

    params: CrawlerParams
    initial_eps: tuple[float, ...] | None
    initial_legs: tuple[float, ...] | None
    rate: float
    command_timeout: float
    max_eps_rate: float
    clock_mode: str
    real_time_factor: float
    lockstep_timeout: float
    frame_id: str
    publish_every: int
    marker_rate: float
    start_paused: bool

    @classmethod
    def from_values(cls, values: Mapping[str, object]) -> SimConfig:
        """Validate a full parameter set; raise ModelError naming the first bad one."""
        def get(name: str) -> object:
            return values.get(name, PARAMETERS[name][0])

        k, length = get("stiffness"), get("rest_length")
        if _is_list(k) and _is_list(length) and len(k) != len(length):  # type: ignore[arg-type]
            raise ModelError("stiffness", f"stiffness and rest_length need one value per "
                                          f"segment each: got {len(k)} and {len(length)}")
        params = CrawlerParams(get("stiffness"), get("rest_length"),  # type: ignore[arg-type]
                               get("friction_forward"),  # type: ignore[arg-type]
                               get("friction_backward"))  # type: ignore[arg-type]
        n = params.segments
        # an empty list in a params file reaches rclpy as "not set" (None)
        eps = finite_vector("initial_eps", get("initial_eps") or [])
        legs = finite_vector("initial_legs", get("initial_legs") or [])
        if eps and len(eps) != n:
            raise ModelError("initial_eps", f"expected {n} values (or none), got {len(eps)}")
        if legs and len(legs) != n + 1:
            raise ModelError("initial_legs", f"expected {n + 1} values (or none), got {len(legs)}")
        try:
            Crawler(params, eps or None, legs or None, record_events=False)
        except ModelError as e:
            raise ModelError("initial_legs" if legs else "initial_eps", e.reason) from None
        mode = get("clock_mode")
        if mode not in CLOCK_MODES:
            raise ModelError("clock_mode",
                             f"must be one of {', '.join(CLOCK_MODES)}, got {mode!r}")
        frame = get("frame_id")
        if not isinstance(frame, str) or not frame:
            raise ModelError("frame_id", f"must be a non-empty string, got {frame!r}")
        every = get("publish_every")
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ModelError("publish_every", f"must be an integer >= 1, got {every!r}")
        return cls(
            params=params, initial_eps=eps or None, initial_legs=legs or None,
            rate=_positive("rate", get("rate")),
            command_timeout=_non_negative("command_timeout", get("command_timeout")),
            max_eps_rate=_positive("max_eps_rate", get("max_eps_rate")),
            clock_mode=str(mode),
            real_time_factor=_non_negative("real_time_factor", get("real_time_factor")),
            lockstep_timeout=_positive("lockstep_timeout", get("lockstep_timeout")),
            frame_id=frame, publish_every=every,
            marker_rate=_non_negative("marker_rate", get("marker_rate")),
            start_paused=bool(get("start_paused")),
        )

    @property
    def period_ns(self) -> int:
        """The sim-mode tick in integer nanoseconds (the stamps are exact multiples)."""
        return max(1, round(1e9 / self.rate))

    def check_command(self, data: object) -> tuple[float, ...]:
        """Validate an ``epsdot`` command; raise ModelError with the reason."""
        n = self.params.segments
        try:
            values = tuple(float(x) for x in data)  # type: ignore[attr-defined]
        except (TypeError, ValueError):
            raise ModelError("eps_rate", f"expected {n} numbers") from None
        if len(values) != n:
            raise ModelError("eps_rate", f"expected {n} values, got {len(values)}")
        for i, x in enumerate(values):
            if not math.isfinite(x):
                raise ModelError(f"eps_rate[{i}]", f"must be finite, got {x!r}")
            if abs(x) > self.max_eps_rate:
                raise ModelError(f"eps_rate[{i}]",
                                 f"|{x:g}| exceeds max_eps_rate {self.max_eps_rate:g}")
        return values


def _is_list(value: object) -> bool:
    return hasattr(value, "__len__") and not isinstance(value, (str, bytes))


def _positive(name: str, value: object) -> float:
    x = finite_number(name, value)
    if x <= 0.0:
        raise ModelError(name, f"must be > 0, got {x:g}")
    return x


def _non_negative(name: str, value: object) -> float:
    x = finite_number(name, value)
    if x < 0.0:
        raise ModelError(name, f"must be >= 0, got {x:g}")
    return x
