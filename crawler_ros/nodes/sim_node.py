"""``crawler_sim``: the exact crawler simulator as a ROS 2 node.

The simulation (clock modes, pacing, the lock-step handshake, watchdog, pause / step /
reset, commands, goals, parameters) is ``crawler_ros.sim.Engine``; this node only moves
messages between DDS and the engine. Who calls the engine: in ``wall`` and ``sim`` a worker
thread (waiting in bounded slices, woken by every command and service), in ``lockstep`` the
executor (the tick runs in the command callback that answers the clock); the services and
actions run on a node of their own (``sim_services``). One lock serialises calls.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Callable, Sequence
from typing import Any, Unpack

from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from .. import dialect, timebase
from ..model import ModelError
from ..parameters import Values
from ..sim import Engine, RunState, SimConfig, SystemClock, TickResult
from ..tables import SIM
from . import qos
from .runner import NameGuard, NodeOptions, declare, run_node, watch
from .sim_services import ENABLE, STANDARD, SimServices, missing_interfaces
from .state_messages import StatePublisher

#: A lock-step tick due within this many seconds is waited for in the callback; longer
#: waits go to the 100 Hz watch timer, so that services are answered in between.
INLINE_WAIT = 0.02
#: Longest uninterrupted wait of the worker thread (a rate change, a signal: within this).
SLICE = 0.05
#: Lockstep: ticks due at once (steps without a controller) made in one callback, at most.
BURST = 256
#: The node name rmw gives an endpoint before its participant is discovered.
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
#: A command refused for its size above this left the DDS reader's memory grown to it: the
#: reader is made again (``_release_oversized``); below it, the memory kept is bounded.
RELEASE_ABOVE_BYTES = 1 << 20


class CrawlerSimNode(Node):
    """The simulator node; see ``crawler_sim --help``."""

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__("crawler_sim", **kwargs)
        values = declare(self, SIM)
        values["use_sim_time"] = self.get_parameter("use_sim_time").value
        cfg = SimConfig.from_values(values)
        self.done = threading.Event()  # set when the node must end (a late name clash)
        self.exit_code = 0
        names = NameGuard(self)
        self.engine = Engine(cfg, SystemClock())
        self.lock = threading.Condition()
        self.out = StatePublisher(self, clock=cfg.clock_mode != "wall")
        self.out.configure(cfg)
        self._log_notices()
        # raw bytes: the size is checked before anything is deserialised
        self._command_specs: list[tuple[type, str, Callable[[Any, int | None], None]]] = [
            (Float64MultiArray, dialect.EPS_RATE,
             lambda m, at: self.engine.command_rate(m.data, at)),
            (Float64MultiArray, dialect.EPS_TARGET,
             lambda m, at: self.engine.command_target(m.data, at)),
            (JointTrajectory, dialect.JOINT_TRAJECTORY, self._trajectory),
            (JointState, dialect.JOINT_COMMANDS,
             lambda m, at: self.engine.command_joints(m.name, m.position, m.velocity,
                                                      m.effort, at))]
        self.commands = [self._command_reader(i) for i in range(len(self._command_specs))]
        self._oversized: set[int] = set()  # readers that held a refused oversized sample
        missing = missing_interfaces()
        if missing:  # said once, in one line
            self.get_logger().warn(
                f"standard interfaces not installed ({', '.join(missing)}: no "
                f"{', '.join(STANDARD[m] for m in missing)}); to enable them, {ENABLE}")
        self.calls = SimServices(self, missing)
        watch(self, SIM, self._validate, self._apply)
        steady = RclClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.create_timer(0.5, names.check, clock=steady)
        self._stop = False
        self._worker: threading.Thread | None = None
        if cfg.clock_mode == "lockstep":
            self.create_timer(0.01, self._watch_lockstep, clock=steady)
        else:
            self._worker = threading.Thread(target=self._run, name="crawler_sim", daemon=True)
            self._worker.start()
        self.get_logger().info(
            f"crawler_sim: N={cfg.segments}, {cfg.clock_mode} clock at {cfg.rate:g} Hz"
            + (f", real_time_factor {cfg.real_time_factor:g}" if cfg.clock_mode != "wall"
               else ""))

    def _validate(self, values: Values) -> SimConfig:
        with self.lock:
            return self.engine.validate(values)

    def _apply(self, cfg: SimConfig) -> None:
        with self.lock:
            self.engine.apply(cfg)
            self.out.configure(cfg)
            self._log_notices()
            self.lock.notify_all()

    def _command_reader(self, index: int) -> Subscription:
        kind, topic, handle = self._command_specs[index]
        return self.create_subscription(kind, topic, self._on_raw(kind, handle, index),
                                        qos.COMMANDS, raw=True)

    def _release_oversized(self) -> None:
        """Give back the memory of a refused oversized command (1 Hz, outside callbacks).

        Fast DDS reassembles a sample into the reader's payload pool, grown to its size and
        kept for reuse (a refused 400 MB command kept 400 MB); Jazzy's rmw_fastrtps offers
        no bound on a reader's sample size for unbounded types (docs/simulator.md). The
        reader is destroyed, which frees its pool, then made again: commands sent while the
        new one is being matched are lost, as for a late subscriber. Not in lockstep: rclpy's
        EventsExecutor keeps a destroyed subscription's reader alive (measured: each
        re-subscription then kept another copy), where the one grown pool is reused."""
        for index in sorted(self._oversized) if not self.engine.lockstep else ():
            self.destroy_subscription(self.commands[index])  # first: the pool is per topic
            self.commands[index] = self._command_reader(index)
            self.get_logger().warn(
                f"{self._command_specs[index][1]}: re-subscribed to give back the memory "
                f"of a refused command above {RELEASE_ABOVE_BYTES} bytes")
        self._oversized.clear()
        _trim_heap()  # the copies rmw and rclpy made of it

    def _on_raw(self, kind: type, handle: Callable[[Any, int | None], None],
                index: int) -> Callable[..., None]:
        """A command topic's callback. The latest command to *arrive* wins, on whichever
        topic: wall and sim run on the SingleThreadedExecutor, whose callbacks of different
        subscriptions run in creation order, not arrival order, so each command carries the
        middleware's reception stamp (MessageInfo) and a command that arrived before the one
        in force is superseded. Lockstep runs on the EventsExecutor, which runs callbacks in
        the order the messages arrived (and cannot hand over MessageInfo)."""
        def on_raw(raw: bytes, info: dict[str, int] | None) -> None:
            # rclpy passes MessageInfo to a callback of exactly two parameters
            arrival = info.get("received_timestamp") if info else None
            with self.lock:
                engine = self.engine
                if len(raw) > max(RELEASE_ABOVE_BYTES, engine.config.command_bytes(
                        kind.__name__)):
                    self._oversized.add(index)  # refused below: its memory is given back
                try:
                    engine.check_size(kind.__name__, len(raw))
                    try:
                        msg = deserialize_message(raw, kind)
                    except Exception:  # noqa: BLE001 - malformed bytes from the wire
                        engine.refuse(f"{kind.__name__}: malformed message")
                    handle(msg, arrival or None)
                except ModelError:
                    self.out.reject(engine.last_rejection)
                    self._log_notices()
                    return
                self.lock.notify_all()
                if engine.lockstep:
                    self._lockstep_go()

        if self.engine.lockstep:
            return lambda raw: on_raw(raw, None)
        return on_raw

    def _trajectory(self, msg: JointTrajectory, arrival: int | None) -> None:
        points = [(timebase.stamp_ns(p.time_from_start), p.positions, p.velocities,
                   p.accelerations) for p in msg.points]
        self.engine.command_trajectory(list(msg.joint_names), points,
                                       timebase.stamp_ns(msg.header.stamp), arrival)

    def set_paused(self, paused: bool) -> None:
        """Pause or resume (the ``~/pause`` service)."""
        with self.lock:
            tick = self.engine.pause(paused)
            if tick is not None:
                self._publish(tick)
            self.lock.notify_all()
            if self.engine.lockstep:
                self._lockstep_go()

    def quit(self) -> None:
        """SetSimulationState QUITTING: end as on a signal (exit 0, everything published)."""
        self.exit_code = 0
        self.done.set()

    # -- who calls the engine ---------------------------------------------------------------

    def _run(self) -> None:
        """Worker thread (wall, sim): poll the engine, wait in interruptible slices."""
        try:
            while True:
                with self.lock:
                    if self._stop:
                        return
                    tick = self.engine.poll()
                    if tick is not None:
                        self._publish(tick)
                        continue
                    self.lock.wait(min(self.engine.wait_s(), SLICE))
        except Exception as e:
            if not self.context.ok():
                return  # SIGINT/SIGTERM shut the context down under our feet: a normal end
            self.get_logger().fatal(f"simulation loop failed: {type(e).__name__}: {e}")
            raise

    def _controller_present(self, starting: bool) -> bool:
        """Lockstep: a /clock subscriber and a command publisher are matched; before a start
        (``starting``) also that one node is both: a recorder's /clock subscription beside a
        controller whose own /clock subscription is not discovered yet is no controller (its
        first /clock would be lost, and the run would wait out lockstep_timeout)."""
        clock = self.out.clock
        if clock is None or clock.get_subscription_count() == 0 or not any(
                s.get_publisher_count() > 0 for s in self.commands):
            return False
        if not starting:
            return True
        # an endpoint whose participant is not discovered yet has no node name: unknown is
        # no one (two unknowns are not one node)
        readers = self.get_subscriptions_info_by_topic("/clock")
        listeners = {(i.node_name, i.node_namespace) for i in readers
                     if i.node_name != UNKNOWN_NODE}
        # every /clock reader our publisher can serve must be matched, not just one: a
        # controller with two (rclpy's use_sim_time reader beside its own) would otherwise
        # miss t = 0 on the one not matched yet (a volatile publisher does not resend)
        servable = sum(1 for i in readers
                       if i.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL)
        if clock.get_subscription_count() < servable:
            return False
        return any((i.node_name, i.node_namespace) in listeners
                   for s in self.commands for i in self.get_publishers_info_by_topic(
                       s.topic_name))

    def _watch_lockstep(self) -> None:
        """100 Hz: who is there, timeouts, waits too long for a callback."""
        with self.lock:
            starting = self.engine.state in (RunState.WAITING, RunState.HOLDING)
            self.engine.set_controller(self._controller_present(starting))
            self._lockstep_go()

    def _lockstep_go(self) -> None:
        """Lockstep (caller holds the lock): tick now if due, or within INLINE_WAIT."""
        engine = self.engine
        wait = engine.wait_s()
        if 0.0 < wait <= INLINE_WAIT and engine.answered:
            self.lock.wait(wait)  # releases the lock while it waits
        for _ in range(BURST):  # steps with nobody to wait for come one after the other
            tick = engine.poll()
            if tick is None:
                break
            self._publish(tick)
            if tick.stepped is None or engine.wait_s() > 0.0:
                break
        self._log_notices()

    def _publish(self, tick: TickResult) -> None:
        self.out.publish(tick)
        if tick.feedback is not None:
            self.calls.goal_feedback(*tick.feedback)
        if tick.stepped is not None:
            self.calls.step_feedback(*tick.stepped)
        if tick.feedback is not None or tick.stepped is not None:
            self.lock.notify_all()  # a call waiting for a goal or steps looks again
        self._log_notices()

    def _log_notices(self) -> None:
        if not self.engine.notices:
            return
        log = self.get_logger()
        for level, text in self.engine.take_notices():
            if level == "warn":  # one call site per severity (rclpy insists)
                log.warn(text)
            else:
                log.info(text)

    def _publish_diagnostics(self) -> None:
        if self._oversized:
            self._release_oversized()
        with self.lock:
            status = self.engine.status()
            self._log_notices()
        self.out.status(*status)

    def close(self) -> None:
        """Stop the worker thread (called before the node is destroyed)."""
        with self.lock:
            self._stop = True
            self.lock.notify_all()
        if self._worker is not None:
            self._worker.join(timeout=5.0)
        self.calls.close()
        e = self.engine
        published = ", ".join(f"{t}={n}" for t, n in self.out.count.items())
        print(f"[crawler_sim] {e.ticks} ticks, published {published}, "
              f"commands {e.accepted} accepted / {e.rejected} rejected", flush=True)


def _trim_heap() -> None:
    """Hand freed heap memory back to the system (glibc keeps freed blocks below its
    mmap threshold, up to 32 MiB, for reuse); nothing where there is no malloc_trim."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``crawler_sim`` (``args``: the whole command line). Lockstep runs on the
    EventsExecutor (measured faster for executor-driven ticks); wall and sim on the
    SingleThreadedExecutor, which lets the worker thread have the GIL."""
    return run_node(CrawlerSimNode, args, table=SIM, events=lambda node: isinstance(
        node, CrawlerSimNode) and node.engine.lockstep)


if __name__ == "__main__":
    raise SystemExit(main())
