"""``crawler_sim``: the exact crawler simulator as a ROS 2 node.

Commands in (``actuation/eps_rate``), exact state out (``state/*``, ``markers``,
``/diagnostics``, ``/clock`` in the sim modes). The solver runs in a worker thread that owns
time; the executor thread only hands it commands, parameter changes and service requests.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from ..model import Crawler, ModelError
from .runner import parameter_values, run_node
from .sim_config import PARAMETERS, READ_ONLY, SimConfig
from .state_messages import MarkerBuilder, StateMessages, event_text, stamp_of

_RANGES = {  # typed scalar parameters: (low, high) ranges for the descriptors
    "rate": (1e-3, 1e6), "command_timeout": (0.0, 3600.0), "max_eps_rate": (1e-9, 1e9),
    "real_time_factor": (0.0, 1e6), "lockstep_timeout": (1e-3, 3600.0),
    "marker_rate": (0.0, 1000.0),
}
_SCALARS = (*_RANGES, "clock_mode", "frame_id", "publish_every", "start_paused")
_SCALAR_TYPES = {**{name: Parameter.Type.DOUBLE for name in _RANGES},
                 "clock_mode": Parameter.Type.STRING, "frame_id": Parameter.Type.STRING,
                 "publish_every": Parameter.Type.INTEGER, "start_paused": Parameter.Type.BOOL}

#: Rejections logged one by one per second before they are summarised.
LOG_BURST = 20


class RejectionLog:
    """Logs every rejected input: each one while they are few, a per-second count in a flood."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.window = 0.0
        self.in_window = 0
        self.suppressed = 0
        self.total = 0
        self.last_reason = ""

    def reject(self, reason: str) -> None:
        """Count and log one rejection."""
        self.total += 1
        self.last_reason = reason
        now = time.monotonic()
        if now - self.window >= 1.0:
            self.flush()
            self.window, self.in_window = now, 0
        self.in_window += 1
        if self.in_window <= LOG_BURST:
            self.node.get_logger().warn(f"rejected command: {reason}")
        else:
            self.suppressed += 1

    def flush(self) -> None:
        """Log how many rejections went unlogged in the last window."""
        if self.suppressed:
            self.node.get_logger().warn(
                f"rejected {self.suppressed} more commands in the last second "
                f"(last: {self.last_reason})")
            self.suppressed = 0


class CrawlerSimNode(Node):
    """The simulator node; see the README's topic table."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("crawler_sim", **kwargs)  # type: ignore[arg-type]
        self._declare_parameters()
        self.config = SimConfig.from_values(parameter_values(self, PARAMETERS))
        cfg = self.config
        self.crawler = Crawler(cfg.params, cfg.initial_eps, cfg.initial_legs)
        self._degenerate_warning(cfg)

        self._lock = threading.Condition()
        self._stop = False
        self._paused = cfg.start_paused
        self._step_requests = 0
        self._resumed = False
        self._command: tuple[float, ...] = (0.0,) * cfg.params.segments
        self._last_command_ns: int | None = None
        self._watchdog_tripped = False
        self._lock_waiting = False
        self._lock_command: tuple[float, ...] | None = None
        self._sim_ns = 0
        self._last_tick_ns = 0
        self.ticks = 0
        # per topic: a shutdown can interrupt a tick between two of its publishes
        self.published = {"legs": 0, "segments": 0, "centroid": 0, "regime": 0}
        self.accepted = 0
        self.lockstep_timeouts = 0
        self.events_total = 0
        self.nonunique_ticks = 0
        self.rejections = RejectionLog(self)

        # deep enough that a slow reader (a recorder's hiccup) is not overwritten at 1 kHz
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_legs = self.create_publisher(JointState, "state/legs", reliable)
        self.pub_segments = self.create_publisher(JointState, "state/segments", reliable)
        self.pub_centroid = self.create_publisher(PointStamped, "state/centroid", reliable)
        self.pub_regime = self.create_publisher(String, "state/regime", reliable)
        self.pub_events = self.create_publisher(String, "state/events", reliable)
        self.pub_markers = self.create_publisher(MarkerArray, "markers", 10)
        self.pub_rejected = self.create_publisher(String, "~/rejected", 100)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_model = self.create_publisher(String, "state/model", latched)
        self._publish_model()
        self.pub_clock = (self.create_publisher(Clock, "/clock", reliable)
                          if cfg.clock_mode != "wall" else None)
        # a deep queue: a burst of commands is counted and answered, not dropped by DDS
        self.create_subscription(Float64MultiArray, "actuation/eps_rate", self._on_command,
                                 QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/step", self._on_step)
        self.add_pre_set_parameters_callback(self._log_parameter_rejection)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._messages = StateMessages(cfg.params.segments, cfg.frame_id)
        self._markers = MarkerBuilder(self.crawler, cfg.frame_id)
        self._last_marker = 0.0
        self._diag_window = (time.monotonic(), 0, 0)
        self.create_timer(1.0, self._publish_diagnostics,
                          clock=RclClock(clock_type=ClockType.STEADY_TIME))
        # lockstep is driven by the executor (the tick runs in the command callback: no thread
        # hand-off in the handshake); wall and sim time are owned by a solver thread
        self._lockstep = cfg.clock_mode == "lockstep"
        self._started = False
        self._waiting_since = 0.0
        self._next_allowed = 0.0
        self._worker: threading.Thread | None = None
        if self._lockstep:
            self.create_timer(0.01, self._lockstep_watch,
                              clock=RclClock(clock_type=ClockType.STEADY_TIME))
        else:
            self._worker = threading.Thread(target=self._run, name="crawler_sim", daemon=True)
            self._worker.start()
        self.get_logger().info(
            f"crawler_sim: N={cfg.params.segments}, {cfg.clock_mode} clock at {cfg.rate:g} Hz"
            + (f", real_time_factor {cfg.real_time_factor:g}" if cfg.clock_mode != "wall"
               else ""))

    # -- parameters -------------------------------------------------------------------------

    def _declare_parameters(self) -> None:
        for name, (default, description) in PARAMETERS.items():
            if name in _RANGES:
                low, high = _RANGES[name]
                d = ParameterDescriptor(description=description, floating_point_range=[
                    FloatingPointRange(from_value=low, to_value=high)])
            elif name == "publish_every":
                d = ParameterDescriptor(description=description, integer_range=[
                    IntegerRange(from_value=1, to_value=1_000_000)])
            elif name in _SCALARS:
                d = ParameterDescriptor(description=description, read_only=name in READ_ONLY)
            else:  # number arrays: accept integers too, our validation converts
                d = ParameterDescriptor(description=description, dynamic_typing=True)
            self.declare_parameter(name, default, d)

    def _validate(self, changes: Sequence[Parameter]) -> SimConfig:
        for p in changes:
            if p.name in READ_ONLY:
                raise ModelError(p.name, "is read-only while the node runs")
            want = _SCALAR_TYPES.get(p.name)
            if want is not None and p.type_ != want:  # typed descriptors: rclpy refuses too
                raise ModelError(p.name, f"expected a {want.name.lower()}, got "
                                         f"{p.type_.name.lower()}")
        cfg = SimConfig.from_values(parameter_values(self, PARAMETERS, changes))
        with self._lock:
            self.crawler.reconfigure(cfg.params, cfg.initial_eps, cfg.initial_legs,
                                     dry_run=True)
        return cfg

    def _log_parameter_rejection(self, changes: list[Parameter]) -> list[Parameter]:
        """Pre-set hook: runs before rclpy's own descriptor checks, so every rejection is
        logged here, whoever rejects it (range, type and read-only are enforced by rclpy)."""
        try:
            self._validate(changes)
        except ModelError as e:
            names = ", ".join(p.name for p in changes)
            self.get_logger().warn(f"rejected parameter change ({names}): {e}")
        return changes

    def _on_set_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        names = ", ".join(p.name for p in changes)
        try:
            cfg = self._validate(changes)
            with self._lock:
                self.crawler.reconfigure(cfg.params, cfg.initial_eps, cfg.initial_legs)
                old = self.config
                self.config = cfg
                if cfg.params != old.params:
                    self._markers = MarkerBuilder(self.crawler, cfg.frame_id)
                if cfg.frame_id != old.frame_id:
                    self._messages = StateMessages(cfg.params.segments, cfg.frame_id)
                    self._markers = MarkerBuilder(self.crawler, cfg.frame_id)
                self._lock.notify_all()
        except ModelError as e:  # already logged by the pre-set hook
            return SetParametersResult(successful=False, reason=str(e))
        self._publish_model()
        self.get_logger().info(f"parameters changed: {names}")
        self._degenerate_warning(cfg)
        return SetParametersResult(successful=True)

    def _degenerate_warning(self, cfg: SimConfig) -> None:
        for a, b in cfg.params.degenerate_ratios():
            self.get_logger().warn(
                f"F-/F+ = {b}/{a}: with {a} leg(s) sliding forward and {b} backward every leg "
                "can sit on a bound; the leg motion is then not unique (least-squares rule, "
                "state/regime says 'nonunique')")

    def _publish_model(self) -> None:
        """``state/model``: the parameters a recording needs to be re-simulated (latched)."""
        cfg = self.config
        p = cfg.params
        self.pub_model.publish(String(data=json.dumps({
            "stiffness": p.stiffness, "rest_length": p.rest_length,
            "friction_forward": p.friction_forward, "friction_backward": p.friction_backward,
            "initial_eps": cfg.initial_eps, "initial_legs": cfg.initial_legs,
            "clock_mode": cfg.clock_mode, "rate": cfg.rate})))

    # -- inputs -----------------------------------------------------------------------------

    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            rate = self.config.check_command(msg.data)
        except ModelError as e:
            self.rejections.reject(str(e))
            self.pub_rejected.publish(String(data=str(e)))
            return
        with self._lock:
            self.accepted += 1
            self._command = rate
            self._last_command_ns = self._now_ns()
            if self._watchdog_tripped:
                self._watchdog_tripped = False
                self.get_logger().info("commands are back; watchdog re-armed")
            if self._lock_waiting and self._lock_command is None:
                self._lock_command = rate
                if self._started and not self._paused:
                    self._lockstep_tick()

    def _on_reset(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        with self._lock:
            self.crawler.reset()
            self._command = (0.0,) * self.config.params.segments
            self._publish_state(self._last_tick_ns, [0.0] * self.config.params.legs,
                                self.crawler.eps_rate, force=True)
            self.pub_events.publish(String(data=json.dumps(
                {"reset": True, "stamp": self._last_tick_ns * 1e-9})))
        res.success, res.message = True, "back to the initial state"
        self.get_logger().info("reset to the initial state")
        return res

    def set_paused(self, paused: bool) -> None:
        """Pause or resume (the ``~/pause`` service)."""
        with self._lock:
            if self._paused and not paused:
                self._resumed = True
            self._paused = paused
            self._lock.notify_all()
            if self._lockstep and not paused and self._lock_command is not None:
                self._lockstep_tick()  # the answer came while paused

    def _on_pause(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        self.set_paused(bool(req.data))
        res.success, res.message = True, "paused" if req.data else "running"
        return res

    def _on_step(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        with self._lock:
            if not self._paused:
                res.success, res.message = False, "not paused: pause first (~/pause true)"
                return res
            if self._lockstep:
                self._lockstep_tick(stepping=True)
            else:
                self._step_requests += 1
                self._lock.notify_all()
        res.success, res.message = True, "one tick"
        return res

    # -- lockstep (executor thread) ----------------------------------------------------------

    def _lockstep_watch(self) -> None:
        """100 Hz wall timer: starts the handshake, and enforces ``lockstep_timeout``."""
        with self._lock:
            cfg = self.config
            if not self._started:
                # a clock tick nobody hears would stall the handshake: start once a /clock
                # subscriber is matched (nothing moves before, so nothing is lost)
                if self._paused or self.pub_clock is None or \
                        self.pub_clock.get_subscription_count() == 0:
                    return
                self._started = True
                self._publish_state(0, [0.0] * cfg.params.legs, self.crawler.eps_rate,
                                    force=True)
                self._lock_waiting = True
                self._waiting_since = self._next_allowed = time.monotonic()
                self._publish_clock()
                return
            if (self._lock_waiting and self._lock_command is None and not self._paused
                    and time.monotonic() - self._waiting_since > cfg.lockstep_timeout):
                self.lockstep_timeouts += 1
                self.get_logger().warn(
                    f"lockstep: no command within {cfg.lockstep_timeout:g} s of clock "
                    f"t={self._sim_ns * 1e-9:.9g}; going on with the last rate",
                    throttle_duration_sec=1.0)
                self._lockstep_tick()

    def _lockstep_tick(self, stepping: bool = False) -> None:
        """One lockstep tick, paced to ``real_time_factor`` (caller holds the lock)."""
        cfg = self.config
        if cfg.real_time_factor > 0.0 and not stepping:
            pace = 1.0 / (cfg.rate * cfg.real_time_factor)
            delay = self._next_allowed - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)  # at most one paced tick: the executor waits that long
            self._next_allowed = max(self._next_allowed, time.monotonic() - 10 * pace) + pace
        self._tick(cfg, False, True, stepping)
        self._waiting_since = time.monotonic()

    # -- the simulation loop (worker thread: wall and sim modes) ---------------------------

    def _now_ns(self) -> int:
        """Node-clock time: wall time in ``wall`` mode, sim time otherwise."""
        if self.config.clock_mode == "wall":
            return self.get_clock().now().nanoseconds
        return self._sim_ns

    def _run(self) -> None:
        try:
            self._loop()
        except Exception as e:
            if not self.context.ok():
                return  # SIGINT/SIGTERM shut the context down under our feet: a normal end
            self.get_logger().fatal(f"simulation loop failed: {type(e).__name__}: {e}")
            raise

    def _loop(self) -> None:
        cfg = self.config
        wall = cfg.clock_mode == "wall"
        n1 = cfg.params.legs
        with self._lock:
            while self._paused and not self._step_requests and not self._stop:
                self._lock.wait(0.1)  # start_paused: nothing is published before the resume
            self._resumed = False
            self._last_tick_ns = self.get_clock().now().nanoseconds if wall else 0
            self._publish_state(self._last_tick_ns, [0.0] * n1, self.crawler.eps_rate,
                                force=True)
            self._publish_clock()
        next_wall = time.monotonic()
        while True:
            with self._lock:
                while self._paused and not self._step_requests and not self._stop:
                    self._lock.wait(0.1)
                if self._stop:
                    return
                stepping = self._paused
                if stepping:
                    self._step_requests -= 1
                if self._resumed and wall:
                    self._zero_tick()  # the pause held still; book it as a zero-rate tick
                    next_wall = time.monotonic()
                self._resumed = False
                cfg = self.config
            period = 1.0 / cfg.rate
            if not stepping:
                pace = period if wall else (period / cfg.real_time_factor
                                            if cfg.real_time_factor > 0 else 0.0)
                if pace > 0.0:
                    next_wall += pace
                    delay = next_wall - time.monotonic()
                    if delay > 0.0:
                        time.sleep(delay)
                    elif delay < -10 * pace:
                        next_wall = time.monotonic()  # fell far behind: do not race to catch up
            with self._lock:
                if self._stop:
                    return
                self._tick(cfg, wall, False, stepping)

    def _applied_rate(self, cfg: SimConfig, lockstep: bool, now_ns: int) -> tuple[float, ...]:
        if lockstep and self._lock_command is not None:
            self._command = self._lock_command
        timeout = cfg.command_timeout
        if timeout > 0.0 and any(self._command):
            last = self._last_command_ns
            if last is None or now_ns - last > timeout * 1e9:
                if not self._watchdog_tripped:
                    self._watchdog_tripped = True
                    self.get_logger().warn(
                        f"no valid command for {timeout:g} s: rates set to zero, rest lengths "
                        "held")
                self._command = (0.0,) * cfg.params.segments
        return self._command

    def _tick(self, cfg: SimConfig, wall: bool, lockstep: bool, stepping: bool) -> None:
        start_ns = self._last_tick_ns
        if wall and not stepping:
            end_ns = max(self.get_clock().now().nanoseconds, start_ns)
        else:
            end_ns = start_ns + cfg.period_ns
        if not wall:
            self._sim_ns = end_ns
        rate = self._applied_rate(cfg, lockstep, end_ns)
        crawler = self.crawler
        before = list(crawler.legs)
        t0 = crawler.time
        dt = (end_ns - start_ns) * 1e-9
        crawler.advance(rate, dt)
        self.ticks += 1
        if not crawler.unique_now:
            self.nonunique_ticks += 1
        velocity = [(b - a) / dt for a, b in zip(before, crawler.legs)] if dt > 0 else \
            [0.0] * len(before)
        self._last_tick_ns = end_ns
        self._publish_events(start_ns, t0)
        self._publish_state(end_ns, velocity, rate, force=stepping)
        self._lock_waiting = lockstep
        self._lock_command = None
        self._publish_clock()

    def _zero_tick(self) -> None:
        now = self.get_clock().now().nanoseconds
        if now > self._last_tick_ns:
            zero = (0.0,) * self.config.params.segments
            self.crawler.advance(zero, (now - self._last_tick_ns) * 1e-9)
            self._last_tick_ns = now
            self._publish_state(now, [0.0] * self.config.params.legs, zero, force=True)

    # -- outputs ----------------------------------------------------------------------------

    def _publish_clock(self) -> None:
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=stamp_of(self._sim_ns)))

    def _publish_events(self, start_ns: int, t0: float) -> None:
        events = self.crawler.events
        if not events:
            return
        self.events_total += len(events)
        base = start_ns * 1e-9 - t0
        for e in events:
            self.pub_events.publish(String(data=event_text(e, base + e.time)))
        events.clear()

    def _publish_state(self, ns: int, velocity: list[float], rate: Sequence[float],
                       force: bool = False) -> None:
        cfg = self.config
        if not force and self.ticks % cfg.publish_every:
            return
        stamp = stamp_of(ns)
        m = self._messages
        m.fill(self.crawler, stamp, velocity, tuple(rate))
        count = self.published
        self.pub_legs.publish(m.legs)
        count["legs"] += 1
        self.pub_segments.publish(m.segments)
        count["segments"] += 1
        self.pub_centroid.publish(m.centroid)
        count["centroid"] += 1
        self.pub_regime.publish(m.regime)
        count["regime"] += 1
        now = time.monotonic()
        if cfg.marker_rate == 0.0 or now - self._last_marker >= 1.0 / cfg.marker_rate:
            self._last_marker = now
            self.pub_markers.publish(self._markers.build(self.crawler, stamp))

    def _publish_diagnostics(self) -> None:
        with self._lock:
            now = time.monotonic()
            t_prev, ticks_prev, events_prev = self._diag_window
            span = max(now - t_prev, 1e-9)
            tick_rate = (self.ticks - ticks_prev) / span
            event_rate = (self.events_total - events_prev) / span
            self._diag_window = (now, self.ticks, self.events_total)
            cfg = self.config
            watchdog = ("disabled" if cfg.command_timeout == 0 else
                        "tripped: rates zero" if self._watchdog_tripped else "ok")
            values = {
                "clock_mode": cfg.clock_mode, "tick_rate_hz": f"{tick_rate:.1f}",
                "ticks": str(self.ticks), "sim_time": f"{self.crawler.time:.9g}",
                "paused": str(self._paused).lower(),
                "commands_accepted": str(self.accepted),
                "commands_rejected": str(self.rejections.total),
                "last_rejection": self.rejections.last_reason,
                "watchdog": watchdog, "events_per_second": f"{event_rate:.1f}",
                "events_total": str(self.events_total),
                "unique": "yes" if self.crawler.unique else "no",
                "nonunique_ticks": str(self.nonunique_ticks),
                "lockstep_timeouts": str(self.lockstep_timeouts),
                "regime": self._messages.regime.data,
            }
        self.rejections.flush()
        warn = self._watchdog_tripped or not self.crawler.unique_now
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if warn else DiagnosticStatus.OK,
            name=f"{self.get_name()}: simulator", hardware_id="crawler",
            message=watchdog if self._watchdog_tripped else
            ("leg motion not unique" if not self.crawler.unique_now else "running"),
            values=[KeyValue(key=k, value=v) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diagnostics.publish(msg)

    def close(self) -> None:
        """Stop the worker thread (called before the node is destroyed)."""
        with self._lock:
            self._stop = True
            self._lock.notify_all()
        if self._worker is not None:
            self._worker.join(timeout=5.0)
        published = ", ".join(f"{t}={n}" for t, n in self.published.items())
        print(f"[crawler_sim] {self.ticks} ticks, published {published}, "
              f"commands {self.accepted} accepted / {self.rejections.total} rejected",
              flush=True)


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``crawler_sim``.

    In ``lockstep`` the executor drives every tick (no worker thread), and the EventsExecutor
    measured faster there; ``wall`` and ``sim`` keep the SingleThreadedExecutor, which lets
    the worker thread have the GIL.
    """
    return run_node(CrawlerSimNode, args, events=_ticks_in_executor)


def _ticks_in_executor(node: Node) -> bool:
    return isinstance(node, CrawlerSimNode) and node.config.clock_mode == "lockstep"


if __name__ == "__main__":
    raise SystemExit(main())
