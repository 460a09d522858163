"""``crawler_replay``: plays a bag (ours or anyone's rosbag2 MCAP) onto its topics.

The recorded bytes are published as they are, with the original timing scaled by ``rate``;
optionally looping, from ``start_offset`` seconds in, for a topic subset, with remaps, and
with ``/clock`` from the recorded log times. A topic is played only if its type is an
installed ROS message type whose definition matches the bag's schema (a bag never chooses
what is imported).

Where the player is and when a message is due is ``bag.player.Player`` (ROS-free); this node
moves messages: it reads the bag in a thread of its own, publishes what is due, and turns
the controls into the player's calls: rosbag2's player services with rosbag2_interfaces'
types (``~/pause``, ``~/resume``, ``~/toggle_paused``, ``~/is_paused``, ``~/play_next``,
``~/burst``, ``~/seek``, ``~/set_rate``, ``~/get_rate``), or where that package is missing
the fallback of ``player_controls`` (said once). ``~/progress`` (latched, and again every
second while it stands still) says where it is. Before playing it waits
(bounded, said once) until the subscribers the graph shows have matched, so that no
subscriber already running loses the head of the bag; before it exits, until every reliable
subscriber has acknowledged the tail. Exit status: 0 played to the end, 1 playing failed,
2 invalid parameters or an unusable bag, 130 / 143 stopped by SIGINT / SIGTERM before the
end (the log says how much was played).
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Unpack

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from .. import timebase
from ..bag import BagReader, MessageDefinitionError, QosError, parse_offered_qos
from ..bag.player import ALL_MESSAGES, ENDED, PAUSED, Player, PlayerError
from ..parameters import ConfigError
from ..tables import REPLAY, REPLAY_ACK_TIMEOUT_S, REPLAY_DISCOVERY_QUIET_S, REPLAY_STEP_TIMEOUT_S
from . import player_controls
from .message_types import message_class
from .qos import CLOCK, COMMANDS, LATCHED, from_bag
from .runner import NodeOptions, declare, ros_duration, run_node

ACK_TIMEOUT_S = REPLAY_ACK_TIMEOUT_S
#: Progress while playing goes out at most this often (wall seconds), and at least every
#: PROGRESS_IDLE_S while paused or held (for subscribers that are not transient-local).
PROGRESS_PERIOD_S = 0.1
PROGRESS_IDLE_S = 1.0
#: The reader thread wakes at least this often while it waits (controls also wake it).
MAX_WAIT_S = 0.5
EXIT_ON_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


class ReplayNode(Node):
    """The replay node."""

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__("crawler_replay", **kwargs)
        p = declare(self, REPLAY)
        bag = p.text("bag")
        if not bag:
            raise ConfigError("bag", "no bag given (-p bag:=PATH)")
        try:
            self.reader = BagReader(Path(bag))
            topics = self.reader.topics()
        except (OSError, ValueError) as e:
            raise ConfigError("bag", str(e)) from None
        remaps = {}
        for r in p.texts("remap"):
            if not r:
                continue
            if ":=" not in r:
                raise ConfigError("remap", f"expected 'from:=to', got {r!r}")
            a, b = r.split(":=", 1)
            remaps[a] = b
        wanted = [t for t in p.texts("topics") if t]
        self.publish_clock = p.flag("publish_clock")
        unknown = sorted(set(wanted) - set(topics))
        if unknown:
            raise ConfigError("topics", f"not in the bag: {', '.join(unknown)}")
        played = [t for t in topics if (not wanted or t in wanted)
                  and not (self.publish_clock and t == "/clock")]
        self.pubs: dict[str, Publisher] = {}
        for t in played:
            info = topics[t]
            try:
                cls = message_class(info.type, info.definition)
                qos = from_bag(parse_offered_qos(info.offered_qos_profiles))
            except (MessageDefinitionError, QosError, ImportError) as e:
                self.get_logger().warn(f"not playing {t}: type {info.type[:80]!r} refused: {e}")
                continue
            try:
                self.pubs[t] = self.create_publisher(cls, remaps.get(t, t), qos)
            except Exception as e:  # noqa: BLE001 - rclpy's invalid-name errors vary
                raise ConfigError("remap", f"cannot publish {t} as {remaps.get(t, t)!r} "
                                           f"({str(e).splitlines()[0][:80]})") from None
        if not self.pubs:
            raise ConfigError("bag", f"{bag}: no topic that can be played")
        self.total = sum(topics[t].count for t in self.pubs)
        start, end = self._range()
        self.player = Player(start, end, rate=p.number("rate"), loop=p.flag("loop"),
                             bag=Path(bag).name,
                             start_offset_ns=timebase.to_ns(p.number("start_offset")),
                             paused=p.flag("start_paused"))
        self.hold = p.flag("hold")
        self.clock_pub = self.create_publisher(Clock, "/clock", CLOCK) if self.publish_clock \
            else None
        self.wait_s = p.number("wait_for_subscribers")
        self.match_s = p.number("match_timeout")
        self.cond = threading.Condition()
        self.stop = threading.Event()
        #: set when the work is over (played, or failed): the runner stops spinning
        self.done = threading.Event()
        self.exit_code = 0
        self.failed: str | None = None
        self.signalled: int | None = None
        self._progress_at = 0.0
        #: the reader has started its timeline (the head waits are over)
        self.reading = False
        self.progress_pub = self.create_publisher(String, "~/progress", LATCHED)
        srv = player_controls.rosbag2_services()
        if srv is not None:
            self._serve_rosbag2(srv)
        else:
            self.get_logger().warn(player_controls.FALLBACK_LINE)
            self._serve_fallback()
        self._publish_progress()
        self.thread = threading.Thread(target=self._play, daemon=True)
        self.thread.start()
        state = " (paused)" if self.player.state == PAUSED else ""
        self.get_logger().info(
            f"playing {len(self.pubs)} topics from {bag} at rate {self.player.rate:g}"
            f"{' (loop)' if self.player.loop else ''}{state}")

    def _range(self) -> tuple[int, int]:
        """The bag's first and last log time (its summary's, or read once if it has none)."""
        start, end = self.reader.start_ns, self.reader.end_ns
        if start is None or end is None:
            times = [m.log_time_ns for m in self.reader.messages(self.pubs)]
            start, end = (min(times), max(times)) if times else (0, 0)
        return start, end

    # -- controls (executor thread) --------------------------------------------------------

    def _serve_rosbag2(self, srv: Any) -> None:
        """rosbag2's player services, with its types and answers."""
        def service(name: str, serve: Any) -> None:
            kind = getattr(srv, player_controls.SERVICES[name])

            def call(req: Any, res: Any) -> Any:
                serve(req, res)
                self._publish_progress()
                return res
            self.create_service(kind, f"~/{name}", call)

        def is_paused(_q: Any, res: Any) -> None:
            with self.cond:
                res.paused = self.player.paused

        def get_rate(_q: Any, res: Any) -> None:
            with self.cond:
                res.rate = self.player.rate

        def play_next(_q: Any, res: Any) -> None:
            res.success = self._step(1) == 1

        def burst(q: Any, res: Any) -> None:
            res.actually_burst = self._step(int(q.num_messages) or ALL_MESSAGES)

        def seek(q: Any, res: Any) -> None:
            res.success = self._seek(timebase.stamp_ns(q.time))

        def set_rate(q: Any, res: Any) -> None:
            res.success = self._set_rate(q.rate)

        service("pause", lambda _q, _r: self._apply(self.player.pause))
        service("resume", lambda _q, _r: self._apply(self.player.resume))
        service("toggle_paused", lambda _q, _r: self._apply(self.player.toggle))
        for name, serve in (("is_paused", is_paused), ("play_next", play_next),
                            ("burst", burst), ("seek", seek), ("set_rate", set_rate),
                            ("get_rate", get_rate)):
            service(name, serve)

    def _serve_fallback(self) -> None:
        """Without rosbag2_interfaces: what a playback bar needs, with standard types."""
        def trigger(action: Any, done: str, refused: str) -> Any:
            def serve(_q: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
                res.success = bool(self._apply(action))
                res.message = done if res.success else refused
                self._publish_progress()
                return res
            return serve

        self.create_service(Trigger, "~/pause", trigger(self.player.pause, "paused",
                                                        "not playing"))
        self.create_service(Trigger, "~/resume", trigger(self.player.resume, "playing",
                                                         "not paused"))
        def seek(msg: Time) -> None:
            self._seek(timebase.stamp_ns(msg))

        def set_rate(msg: Float64) -> None:
            self._set_rate(msg.data)

        self.create_subscription(Time, "~/seek", seek, COMMANDS)
        self.create_subscription(Float64, "~/set_rate", set_rate, COMMANDS)

    def _apply(self, action: Any) -> Any:
        with self.cond:
            done = action()
            self.cond.notify_all()
        return done

    def _seek(self, ns: int) -> bool:
        """Stand at log time ``ns`` if it lies in the bag (else refused, nothing changes);
        /clock follows at once, also while paused."""
        with self.cond:
            inside = self.player.contains(ns)
            at = self.player.seek(ns) if inside else 0
            self.cond.notify_all()
        start = self.player.start_ns
        if not inside:
            self.get_logger().warn(
                f"seek refused: {timebase.seconds(ns - start):.3f} s is outside the bag "
                f"(0..{timebase.seconds(self.player.end_ns - start):.3f} s)",
                throttle_duration_sec=1.0)
            return False
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=_time(at)))
        self.get_logger().info(f"seek to {timebase.seconds(at - start):.3f} s into the bag",
                               throttle_duration_sec=1.0)
        self._publish_progress()
        return True

    def _set_rate(self, rate: float) -> bool:
        try:
            with self.cond:
                rate = self.player.set_rate(rate)
                self.cond.notify_all()
        except PlayerError as e:
            self.get_logger().warn(f"set_rate refused: {e}", throttle_duration_sec=1.0)
            return False
        self.get_logger().info(f"rate {rate:g}", throttle_duration_sec=1.0)
        self._publish_progress()
        return True

    def _step(self, count: int) -> int:
        """play_next / burst: let ``count`` messages out while paused and answer once they
        are published; how many were. A step waits for the head waits to end (bounded by
        their parameters) and gives up after REPLAY_STEP_TIMEOUT_S without a message; the
        end of the bag, a seek or a resume ends it early."""
        with self.cond:
            before = self.player.played
            if not self.player.play_next(count):
                if not self.player.paused:
                    self.get_logger().warn("play_next / burst refused: not paused",
                                           throttle_duration_sec=1.0)
                return 0
            self.cond.notify_all()
            heads = time.monotonic() + self.match_s + self.wait_s
            last, since = before, time.monotonic()
            while self.player.stepping and not self.stop.is_set() and self.context.ok():
                now = time.monotonic()
                if self.player.played != last or not self.reading:
                    last, since = self.player.played, now
                    if not self.reading and now >= heads + REPLAY_STEP_TIMEOUT_S:
                        break
                elif now - since >= REPLAY_STEP_TIMEOUT_S:
                    break
                self.cond.wait(0.05)
            self.player.cancel_steps()
            return self.player.played - before

    def _idle_progress(self) -> None:
        if time.monotonic() - self._progress_at >= PROGRESS_IDLE_S:
            self._publish_progress()

    def _publish_progress(self) -> None:
        with self.cond:
            text = self.player.progress().to_json()
        self._progress_at = time.monotonic()
        try:
            self.progress_pub.publish(String(data=text))
        except Exception:  # noqa: BLE001 - the context is going down (shutdown)
            pass

    # -- the reader thread -----------------------------------------------------------------

    def _play(self) -> None:
        try:
            self._wait_for_matches()
            self._wait_for_subscribers()
            self._read()
            self._wait_for_acks()
            if self.finished:
                self.get_logger().info(f"replay finished: {self.player.played} messages")
        except Exception as e:  # noqa: BLE001 - reported in one line, exit status 1
            self.failed = f"{type(e).__name__}: {e}"
            self.exit_code = 1
            if self.context.ok():
                self.get_logger().error(f"replay failed: {self.failed}")
        finally:
            self.done.set()

    def _all_pubs(self) -> list[Publisher]:
        return [*self.pubs.values(), *([self.clock_pub] if self.clock_pub else [])]

    def _wait_for_matches(self) -> None:
        """Until every subscriber the graph shows on a played topic has matched, once the
        graph shows another node and has not changed (nodes, subscribers) for
        REPLAY_DISCOVERY_QUIET_S; at most ``match_timeout``, said once."""
        if not self.match_s:
            return
        start = time.monotonic()
        deadline = start + self.match_s
        me = self.get_fully_qualified_name()
        seen: object = None
        quiet_since = start
        said = False
        missing: list[str] = []
        others: list[str] = []
        while not self.stop.is_set():
            now = time.monotonic()
            others = sorted(n for n in self.get_fully_qualified_node_names() if n != me)
            pubs = self._all_pubs()
            counts = [self.count_subscribers(p.topic_name) for p in pubs]
            if (others, counts) != seen:
                seen, quiet_since = (others, counts), now
            missing = [f"{p.topic_name} ({p.get_subscription_count()} of {n})"
                       for p, n in zip(pubs, counts) if p.get_subscription_count() < n]
            if others and not missing and now - quiet_since >= REPLAY_DISCOVERY_QUIET_S:
                return
            if not said and (missing or now - start >= REPLAY_DISCOVERY_QUIET_S):
                said = True
                what = (f"the subscribers already there to match: {', '.join(missing[:4])}"
                        if missing else "the ROS graph (no other node seen yet)")
                self.get_logger().info(f"waiting up to {self.match_s:g} s for {what}")
            if now >= deadline:
                break
            self.stop.wait(0.01)
        if missing:
            self.get_logger().warn(f"playing although not every subscriber matched within "
                                   f"{self.match_s:g} s: {', '.join(missing[:4])}")
        elif not others:
            self.get_logger().info(f"no other node seen within {self.match_s:g} s: playing")

    def _wait_for_subscribers(self) -> None:
        """``wait_for_subscribers``: at most that long for one subscriber on every topic."""
        deadline = time.monotonic() + self.wait_s
        while self.wait_s and time.monotonic() < deadline and not self.stop.is_set():
            if all(p.get_subscription_count() > 0 for p in self.pubs.values()):
                return
            self.stop.wait(0.01)

    def _read(self) -> None:
        """Publish every message when it is due, reading again after a seek or a loop."""
        with self.cond:
            self.player.start()  # the timeline starts now, after the waits
            self.reading = True
            self.cond.notify_all()
        while not self.stop.is_set():
            with self.cond:
                generation, start = self.player.generation, self.player.read_from_ns
            if not self._pass(generation, start):
                continue  # a seek: read again from its position
            with self.cond:
                if self.player.generation != generation:
                    continue  # a seek at the very end
                looped = self.player.at_end()
                self.cond.notify_all()  # a burst to the end of the pass is over
                if looped:
                    continue
            self._publish_progress()
            if not self.hold:
                return
            with self.cond:  # hold: stay at the end until a seek (or a signal)
                while self.player.generation == generation and not self.stop.is_set():
                    self.cond.wait(MAX_WAIT_S)
                    self._idle_progress()

    def _pass(self, generation: int, start: int) -> bool:
        """One read through the bag from ``start``; False if a seek (or a stop) cut it."""
        for m in self.reader.messages(self.pubs):
            if m.log_time_ns < start:
                if self.player.generation != generation or self.stop.is_set():
                    return False
                continue
            with self.cond:
                while True:
                    if self.stop.is_set() or self.player.generation != generation:
                        return False
                    wait = self.player.due_in(m.log_time_ns)
                    if wait <= 0:
                        break
                    self.cond.wait(min(wait, MAX_WAIT_S))
                    self._idle_progress()
                if self.clock_pub is not None:
                    self.clock_pub.publish(Clock(clock=_time(m.log_time_ns)))
                self.pubs[m.topic].publish(m.data)
                self.player.published(m.log_time_ns)
                stepped = self.player.state == PAUSED and not self.player.stepping
                if self.player.state == PAUSED:
                    self.cond.notify_all()  # a play_next or burst waits for this
            if stepped or time.monotonic() - self._progress_at >= PROGRESS_PERIOD_S:
                self._publish_progress()
        return not self.stop.is_set()

    def _wait_for_acks(self) -> None:
        """The tail reaches every reliable subscriber before the process ends."""
        deadline = time.monotonic() + ACK_TIMEOUT_S
        for pub in [*self._all_pubs(), self.progress_pub]:
            left = deadline - time.monotonic()
            if left <= 0 or self.stop.is_set():
                break
            if not pub.wait_for_all_acked(timeout=ros_duration(left)):
                self.get_logger().warn(f"{pub.topic_name}: not every subscriber acknowledged "
                                       f"the last messages within {ACK_TIMEOUT_S:g} s")

    @property
    def finished(self) -> bool:
        """Played to the end of the bag (and, with ``hold``, not sought back since)."""
        return self.player.state == ENDED

    def summary(self) -> str:
        """How much was played: the line said when a signal cut the replay short."""
        with self.cond:
            p = self.player.progress()
        at = timebase.seconds(p.time_ns - p.start_ns)
        span = timebase.seconds(p.end_ns - p.start_ns)
        how = "stopped while looping" if p.loop else "stopped before the end"
        return (f"{how}: at {at:.3f} s of {span:.3f} s of the bag, {p.played} messages "
                f"played ({self.total} in the bag)")

    def close(self) -> None:
        """Stop playing."""
        self.stop.set()
        with self.cond:
            self.cond.notify_all()
        if self.thread is not threading.current_thread():
            self.thread.join(timeout=5.0)


def _time(ns: int) -> Time:
    sec, nanosec = timebase.split_ns(ns)
    return Time(sec=sec, nanosec=nanosec)


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``crawler_replay``: exit 0 when played to the end, 1 if playing failed,
    2 for invalid parameters or an unusable bag, 130 / 143 when SIGINT / SIGTERM cut it short."""
    made: list[ReplayNode] = []

    def factory() -> ReplayNode:
        node = ReplayNode()
        made.append(node)
        # the runner's handlers stop the spin; note which signal it was, to say so
        for sig in EXIT_ON_SIGNAL:
            before = signal.getsignal(sig)

            def note(number: int, frame: object, before: Any = before) -> None:
                node.signalled = number
                if callable(before):
                    before(number, frame)
            signal.signal(sig, note)
        return node

    # the runner's own signal handling (events predicate False: the plain executor, spun in
    # short slices); the node's ``done`` event ends the spin when the work is over
    code = run_node(factory, args, events=lambda _node: False, table=REPLAY)
    if code != 0 or not made:
        return code
    node = made[0]
    if node.failed:
        print(f"[crawler_replay] replay failed: {node.failed}", flush=True)
        return 1
    if not node.finished:
        print(f"[crawler_replay] {node.summary()}", flush=True)
        if node.player.loop:
            return 0  # a loop has no end: a signal is how it ends
        return EXIT_ON_SIGNAL.get(signal.Signals(node.signalled), 130) if node.signalled \
            else 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
