"""``crawler_replay``: plays a bag (ours or anyone's rosbag2 MCAP) onto its topics.

The recorded bytes are published as they are, with the original timing scaled by ``rate``;
optionally looping, from ``start_offset`` seconds in, for a topic subset, with remaps, and
with ``/clock`` from the recorded log times. A topic is played only if its type is an
installed ROS message type whose definition matches the bag's schema (a bag never chooses
what is imported). Before it exits, the player waits until every reliable subscriber has
acknowledged the last messages. A failure while playing exits with status 1.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from .. import timebase
from ..bag import BagReader, MessageDefinitionError, QosError, parse_offered_qos
from ..parameters import ConfigError
from ..tables import REPLAY, REPLAY_ACK_TIMEOUT_S
from .message_types import message_class
from .qos import CLOCK, from_bag
from .runner import declare, ros_duration, run_node

ACK_TIMEOUT_S = REPLAY_ACK_TIMEOUT_S


class ReplayNode(Node):
    """The replay node."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("crawler_replay", **kwargs)  # type: ignore[arg-type]
        p = declare(self, REPLAY)
        if not p["bag"]:
            raise ConfigError("bag", "no bag given (-p bag:=PATH)")
        try:
            self.reader = BagReader(Path(str(p["bag"])))
            topics = self.reader.topics()
        except (OSError, ValueError) as e:
            raise ConfigError("bag", str(e)) from None
        self.rate = float(p["rate"])  # type: ignore[arg-type]
        self.loop = bool(p["loop"])
        self.start_offset_ns = timebase.to_ns(float(p["start_offset"]))  # type: ignore[arg-type]
        remaps = {}
        for r in p["remap"]:  # type: ignore[union-attr]
            if not r:
                continue
            if ":=" not in r:
                raise ConfigError("remap", f"expected 'from:=to', got {r!r}")
            a, b = r.split(":=", 1)
            remaps[a] = b
        wanted = [t for t in p["topics"] if t]  # type: ignore[union-attr]
        self.publish_clock = bool(p["publish_clock"])
        unknown = sorted(set(wanted) - set(topics))
        if unknown:
            raise ConfigError("topics", f"not in the bag: {', '.join(unknown)}")
        played = [t for t in topics if (not wanted or t in wanted)
                  and not (self.publish_clock and t == "/clock")]
        self.pubs = {}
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
            raise ConfigError("bag", f"{p['bag']}: no topic that can be played")
        self.clock_pub = self.create_publisher(Clock, "/clock", CLOCK) if self.publish_clock \
            else None
        self.wait_s = float(p["wait_for_subscribers"])  # type: ignore[arg-type]
        self.paused = threading.Event()
        self.stop = threading.Event()
        self.published = 0
        self.failed: str | None = None
        self.create_service(Trigger, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/resume", self._on_resume)
        self.thread = threading.Thread(target=self._play, daemon=True)
        self.thread.start()
        self.get_logger().info(f"playing {len(self.pubs)} topics from {p['bag']} at "
                               f"rate {self.rate:g}{' (loop)' if self.loop else ''}")

    def _on_pause(self, _q: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self.paused.set()
        res.success, res.message = True, "paused"
        return res

    def _on_resume(self, _q: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self.paused.clear()
        res.success, res.message = True, "playing"
        return res

    def _play(self) -> None:
        try:
            deadline = time.monotonic() + self.wait_s
            while self.wait_s and time.monotonic() < deadline and not self.stop.is_set():
                if all(p.get_subscription_count() > 0 for p in self.pubs.values()):
                    break
                time.sleep(0.01)
            while not self.stop.is_set():
                self._play_once()
                if not self.loop:
                    break
            self._wait_for_acks()
            self.get_logger().info(f"replay finished: {self.published} messages")
        except Exception as e:  # noqa: BLE001 - reported in one line, exit status 1
            self.failed = f"{type(e).__name__}: {e}"
            if self.context.ok():
                self.get_logger().error(f"replay failed: {self.failed}")
        finally:
            if not self.stop.is_set():
                # end the node's spin the way a user would: the runner's signal handler
                # stops the loop and tears down in the main thread (a context shut down
                # from this thread left executors half-destroyed)
                os.kill(os.getpid(), signal.SIGTERM)

    def _wait_for_acks(self) -> None:
        """The tail reaches every reliable subscriber before the process ends."""
        deadline = time.monotonic() + ACK_TIMEOUT_S
        pubs = [*self.pubs.values(), *([self.clock_pub] if self.clock_pub else [])]
        for pub in pubs:
            left = deadline - time.monotonic()
            if left <= 0 or self.stop.is_set():
                break
            if not pub.wait_for_all_acked(timeout=ros_duration(left)):
                self.get_logger().warn(f"{pub.topic_name}: not every subscriber acknowledged "
                                       f"the last messages within {ACK_TIMEOUT_S:g} s")

    def _play_once(self) -> None:
        first: int | None = None
        wall0 = time.monotonic()
        paused_for = 0.0
        for m in self.reader.messages(self.pubs):
            if first is None:
                first = m.log_time_ns
            offset = m.log_time_ns - first - self.start_offset_ns
            if offset < 0:
                continue
            while self.paused.is_set() and not self.stop.is_set():
                t = time.monotonic()
                time.sleep(0.01)
                paused_for += time.monotonic() - t
            if self.stop.is_set():
                return
            delay = wall0 + paused_for + timebase.seconds(offset) / self.rate - time.monotonic()
            if delay > 0:
                self.stop.wait(delay)
            if self.clock_pub is not None:
                sec, nanosec = timebase.split_ns(m.log_time_ns)
                self.clock_pub.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))
            self.pubs[m.topic].publish(m.data)
            self.published += 1

    def close(self) -> None:
        """Stop playing."""
        self.stop.set()
        if self.thread is not threading.current_thread():
            self.thread.join(timeout=5.0)




def main(args: Sequence[str] | None = None) -> int:
    """Console script ``crawler_replay``: exit 0 when played, 1 if playing failed, 2 for
    invalid parameters or an unusable bag."""
    made: list[ReplayNode] = []

    def factory() -> ReplayNode:
        made.append(ReplayNode())
        return made[-1]

    # the runner's own signal handling (events predicate False: the plain executor, spun in
    # short slices) so that the player thread ends the run with a signal, cleanly
    code = run_node(factory, args, events=lambda _node: False, table=REPLAY)
    if code == 0 and made and made[0].failed:
        print(f"[crawler_replay] replay failed: {made[0].failed}", flush=True)
        return 1
    return code


if __name__ == "__main__":
    raise SystemExit(main())
