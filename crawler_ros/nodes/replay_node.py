"""``crawler_replay``: plays a bag (ours or anyone's rosbag2 MCAP) onto its topics.

The recorded bytes are published as they are, with the original timing scaled by ``rate``;
optionally looping, from ``start_offset`` seconds in, for a topic subset, with remaps, and
with ``/clock`` from the recorded log times.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from pathlib import Path

import yaml
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from ..bag import BagReader
from ..model import ModelError
from .recorder_node import message_class
from .runner import parameter_values, run_node
from .state_messages import stamp_of

PARAMETERS: dict[str, tuple[object, str]] = {
    "bag": ("", "bag directory or .mcap file to play"),
    "rate": (1.0, "speed factor (2.0 = twice as fast)"),
    "loop": (False, "start again at the end"),
    "start_offset": (0.0, "seconds into the bag to start at"),
    "topics": ([""], "topics to play (empty = all)"),
    "remap": ([""], "'from:=to' topic remaps"),
    "publish_clock": (False, "publish /clock from the recorded log times (the recorded "
                             "/clock, if any, is then not played)"),
    "wait_for_subscribers": (0.0, "seconds to wait, at most, for a subscriber on every "
                                  "played topic before starting"),
}


def _qos(offered: str) -> QoSProfile:
    """A publisher QoS like the recorded publishers' (reliable / transient local if they were)."""
    profiles = yaml.safe_load(offered) if offered else []
    profiles = profiles or [{}]
    reliable = all(p.get("reliability", "reliable") == "reliable" for p in profiles)
    latched = all(p.get("durability", "volatile") == "transient_local" for p in profiles)
    depth = max(int(p.get("depth", 10) or 10) for p in profiles)
    return QoSProfile(depth=max(depth, 100), reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


class ReplayNode(Node):
    """The replay node."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("crawler_replay", **kwargs)  # type: ignore[arg-type]
        for name, (default, description) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=description,
                                                                      read_only=True))
        p = parameter_values(self, PARAMETERS)
        if not p["bag"]:
            raise ModelError("bag", "no bag given (-p bag:=PATH)")
        try:
            self.reader = BagReader(Path(str(p["bag"])))
            topics = self.reader.topics()
        except (OSError, ValueError) as e:
            raise ModelError("bag", str(e)) from None
        self.rate = float(p["rate"])  # type: ignore[arg-type]
        if self.rate <= 0.0:
            raise ModelError("rate", f"must be > 0, got {self.rate:g}")
        self.loop = bool(p["loop"])
        self.start_offset_ns = int(float(p["start_offset"]) * 1e9)  # type: ignore[arg-type]
        remaps = {}
        for r in p["remap"]:  # type: ignore[union-attr]
            if not r:
                continue
            if ":=" not in r:
                raise ModelError("remap", f"expected 'from:=to', got {r!r}")
            a, b = r.split(":=", 1)
            remaps[a] = b
        wanted = [t for t in p["topics"] if t]  # type: ignore[union-attr]
        self.publish_clock = bool(p["publish_clock"])
        self.played = [t for t in topics if (not wanted or t in wanted)
                       and not (self.publish_clock and t == "/clock")]
        unknown = sorted(set(wanted) - set(topics))
        if unknown:
            raise ModelError("topics", f"not in the bag: {', '.join(unknown)}")
        self.pubs = {}
        for t in self.played:
            info = topics[t]
            try:
                cls = message_class(info.type)
            except (ValueError, ModuleNotFoundError, AttributeError) as e:
                self.get_logger().warn(f"not playing {t}: type {info.type} unknown here ({e})")
                continue
            self.pubs[t] = self.create_publisher(cls, remaps.get(t, t),
                                                 _qos(info.offered_qos_profiles))
        self.clock_pub = self.create_publisher(Clock, "/clock", 10) if self.publish_clock \
            else None
        self.wait_s = float(p["wait_for_subscribers"])  # type: ignore[arg-type]
        self.paused = threading.Event()
        self.stop = threading.Event()
        self.published = 0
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
            self.get_logger().info(f"replay finished: {self.published} messages")
        except Exception as e:
            if self.context.ok():
                self.get_logger().error(f"replay failed: {type(e).__name__}: {e}")
        finally:
            self.context.try_shutdown()  # ends the spin: the process exits 0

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
            delay = wall0 + paused_for + offset * 1e-9 / self.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if self.clock_pub is not None:
                self.clock_pub.publish(Clock(clock=stamp_of(m.log_time_ns)))
            self.pubs[m.topic].publish(m.data)
            self.published += 1

    def close(self) -> None:
        """Stop playing."""
        self.stop.set()
        self.thread.join(timeout=5.0)


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``crawler_replay``."""
    return run_node(ReplayNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
