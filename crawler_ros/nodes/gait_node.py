"""``crawler_gait``: plays a gait on ``actuation/eps_rate``, open or closed loop.

With ``use_sim_time`` it answers every ``/clock`` message with the rate for the tick that
follows (the lock-step handshake of ``crawler_sim``), so phase switches land on ticks and the
run is exact; on wall time it publishes at ``command_rate`` Hz.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from ..control import CalibratedGait, PhaseTable
from ..model import CrawlerParams, ModelError, Step
from ..model.params import finite_number
from ..model.scenario import load_schedule_file
from ..model.strategies import gait_steps
from .runner import parameter_values, run_node

PARAMETERS: dict[str, tuple[object, str]] = {
    "gait": ("backward", "backward | forward | both_ways | both_ways_reverse | sawtooth | lean "
                         "| file"),
    "amplitude": (6.0, "eta*tau: change of eps per phase"),
    "phase_duration": (0.5, "tau, seconds per phase"),
    "periods": (0, "periods to play (0 = until stopped)"),
    "gait_file": ("", "gait: file -> a YAML list of phases, as the schedule: of a schedule file"),
    "closed_loop": (False, "calibrated gait from the measured tension (backward, lean, forward)"),
    "segments": (0, "N (0 = read it from state/segments)"),
    "command_rate": (50.0, "Hz of the commands on wall time (without use_sim_time)"),
    # the model, for the closed loop (must match the simulator: that is the calibration)
    "stiffness": ([1.0, 1.0], "closed loop: k_i of the simulated crawler"),
    "rest_length": ([1.0, 1.0], "closed loop: L_i"),
    "friction_forward": ([1.0], "closed loop: F+"),
    "friction_backward": ([1.5], "closed loop: F-"),
}

CLOSED_LOOP_GAITS = {"backward": -1, "lean": -1, "forward": 1}


def phases_for(values: dict[str, object], segments: int) -> list[Step]:
    """One period of the configured open-loop gait."""
    name = str(values["gait"])
    if name == "file":
        path = str(values["gait_file"])
        if not path:
            raise ModelError("gait_file", "gait is 'file' but gait_file is empty")
        return load_schedule_file(Path(path), segments)
    amplitude = finite_number("amplitude", values["amplitude"])
    tau = finite_number("phase_duration", values["phase_duration"])
    return gait_steps(name, amplitude, tau, segments)


class CrawlerGaitNode(Node):
    """The gait controller."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("crawler_gait", **kwargs)  # type: ignore[arg-type]
        for name, (default, description) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(
                description=description, dynamic_typing=isinstance(default, list)))
        self.values = parameter_values(self, PARAMETERS)
        self._validate(self.values, int(self.values["segments"]) or None)
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(Float64MultiArray, "actuation/eps_rate", reliable)
        self.pub_phase = self.create_publisher(String, "gait/phase", reliable)
        self.segments: int | None = int(self.values["segments"]) or None
        self.table: PhaseTable | None = None
        self.closed: CalibratedGait | None = None
        self.start_ns: int | None = None
        self.last_label = ""
        self.finished = False
        self.tension: dict[int, tuple[float, ...]] = {}  # stamp -> tension, closed loop
        self.pending_clock: int | None = None
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.create_subscription(JointState, "state/segments", self._on_state, reliable)
        if self.sim_time:
            self.create_subscription(Clock, "/clock", self._on_clock, reliable)
        else:
            self.create_timer(1.0 / finite_number("command_rate", self.values["command_rate"]),
                              self._on_timer)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self.segments:
            self._build(self.segments)
        self.get_logger().info(
            f"crawler_gait: {self.values['gait']}"
            f"{' (closed loop)' if self.values['closed_loop'] else ''}, "
            f"{'answering /clock' if self.sim_time else 'on wall time'}")

    # -- configuration ------------------------------------------------------------------

    def _validate(self, values: dict[str, object], segments: int | None) -> None:
        periods = values["periods"]
        if isinstance(periods, bool) or not isinstance(periods, int) or periods < 0:
            raise ModelError("periods", f"must be an integer >= 0, got {periods!r}")
        seg = values["segments"]
        if isinstance(seg, bool) or not isinstance(seg, int) or seg < 0:
            raise ModelError("segments", f"must be an integer >= 0, got {seg!r}")
        if not isinstance(values["closed_loop"], bool):
            raise ModelError("closed_loop", "must be a bool")
        n = segments or 2
        phases = phases_for(values, n)
        if values["closed_loop"]:
            self._calibrated(values, phases, n)

    def _calibrated(self, values: dict[str, object], phases: list[Step],
                    n: int) -> CalibratedGait:
        name = str(values["gait"])
        if name not in CLOSED_LOOP_GAITS:
            raise ModelError("closed_loop", f"supported for {', '.join(CLOSED_LOOP_GAITS)}, "
                                            f"not {name!r}")
        params = CrawlerParams(
            values["stiffness"], values["rest_length"],  # type: ignore[arg-type]
            values["friction_forward"], values["friction_backward"])  # type: ignore[arg-type]
        if params.segments != n:
            raise ModelError("stiffness", f"the closed loop model has {params.segments} "
                                          f"segments, the crawler {n}")
        table = PhaseTable(phases)
        max_rate = max(max(abs(r) for r in p.eps_rate) for p in phases)
        return CalibratedGait(params, table.stroke_per_period(), max_rate,
                              CLOSED_LOOP_GAITS[name])

    def _build(self, segments: int) -> None:
        phases = phases_for(self.values, segments)
        self.table = PhaseTable(phases, int(self.values["periods"]))  # type: ignore[arg-type]
        self.closed = (self._calibrated(self.values, phases, segments)
                       if self.values["closed_loop"] else None)
        self.segments = segments

    def _on_set_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        values = parameter_values(self, PARAMETERS, changes)
        try:
            self._validate(values, self.segments)
        except ModelError as e:
            self.get_logger().warn(f"rejected parameter change: {e}")
            return SetParametersResult(successful=False, reason=str(e))
        self.values = values
        if self.segments:
            self._build(self.segments)  # restarts the gait at the next clock
        self.start_ns = None
        self.finished = False
        return SetParametersResult(successful=True)

    # -- inputs ---------------------------------------------------------------------------

    def _on_state(self, msg: JointState) -> None:
        if self.segments is None:
            self._build(len(msg.name))
            self.get_logger().info(f"crawler has {len(msg.name)} segments")
        if self.closed is not None:
            ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            self.tension[ns] = tuple(msg.effort)
            if len(self.tension) > 64:
                for old in sorted(self.tension)[:-32]:
                    del self.tension[old]
            if self.pending_clock == ns:
                self._answer(ns)

    def _on_clock(self, msg: Clock) -> None:
        ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if self.closed is not None and ns not in self.tension:
            self.pending_clock = ns  # answer once the state at this clock time is in
            return
        self._answer(ns)

    def _on_timer(self) -> None:
        self._answer(self.get_clock().now().nanoseconds)

    # -- output ---------------------------------------------------------------------------

    def _answer(self, now_ns: int) -> None:
        self.pending_clock = None
        if self.table is None or self.finished:
            return
        if self.start_ns is None:
            self.start_ns = now_ns
            # the first answer must not be lost before the simulator's subscription matches
            for _ in range(500):  # bounded: 5 s
                if self.pub.get_subscription_count() > 0:
                    break
                time.sleep(0.01)
        if self.closed is not None:
            rate, label = self._closed_loop_rate(now_ns)
        else:
            at = self.table.at(now_ns - self.start_ns)
            if at is None:
                rate, label = (0.0,) * self.segments, "finished"  # type: ignore[operator]
            else:
                rate, label = at.rate, f"period={at.period} phase={at.phase}"
        if label == "finished":
            self.finished = True
            self.get_logger().info("gait finished; rates zero")
        self.pub.publish(Float64MultiArray(data=list(rate)))
        if label != self.last_label:
            self.last_label = label
            self.pub_phase.publish(String(data=f"gait={self.values['gait']} {label}"))

    def _closed_loop_rate(self, now_ns: int) -> tuple[tuple[float, ...], str]:
        closed = self.closed
        assert closed is not None and self.table is not None
        periods = self.table.periods
        if periods and closed.period >= periods:
            return (0.0,) * closed.n, "finished"
        tension = self.tension.get(now_ns)
        if tension is None:  # wall time: the newest state
            tension = self.tension[max(self.tension)] if self.tension else (0.0,) * closed.n
        dt = 1.0 / finite_number("command_rate", self.values["command_rate"])
        if self.sim_time:
            dt = self._tick_s(now_ns)
        rate = closed.rate(tension, dt)
        return rate, f"period={closed.period} phase={closed.phase} leg={closed.leg + 1}"

    def _tick_s(self, now_ns: int) -> float:
        """The simulator's tick, from the spacing of the states received (lock-step)."""
        stamps = sorted(s for s in self.tension if s <= now_ns)
        if len(stamps) >= 2:
            return (stamps[-1] - stamps[-2]) * 1e-9
        return 0.01


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``crawler_gait``."""
    return run_node(CrawlerGaitNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
