"""``crawler_recorder``: records topics to a bag (rosbag2 dialect of MCAP) as they come.

Subscriptions are raw (``raw=True``): the bytes are written as they came over DDS, never
deserialized. Topics are discovered as they appear; each is subscribed with QoS compatible
with its publishers, and their offered QoS and type hash go into the bag.
"""

from __future__ import annotations

import importlib
import re
import time
from collections.abc import Sequence
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from ..bag import BagExistsError, BagWriter, MessageDefinitionError, QosProfile, new_bag_path
from ..model import ModelError
from .runner import parameter_values, run_node

#: Recorded by default, relative names resolved in the recorder's namespace.
DEFAULT_TOPICS = ["state/legs", "state/segments", "state/centroid", "state/regime",
                  "state/events", "state/model", "markers", "actuation/eps_rate", "gait/phase",
                  "crawler_sim/rejected", "/clock", "/diagnostics"]

PARAMETERS: dict[str, tuple[object, str]] = {
    "output": ("", "bag directory; empty = a new runs/<timestamp> (an existing path is refused)"),
    "topics": (DEFAULT_TOPICS, "topics to record (relative names are in our namespace)"),
    "regex": ("", "also record every topic whose full name matches this regex"),
    "exclude": ([""], "topics never to record"),
    "exclude_regex": ("", "never record topics whose full name matches this regex"),
    "compression": ("zstd", "chunk compression: zstd | lz4 | none"),
    "chunk_size": (1024 * 1024, "bytes per MCAP chunk"),
    "split_size": (0, "start a new file after this many bytes (0 = never)"),
    "split_duration": (0.0, "start a new file after this many seconds (0 = never)"),
    "discovery_period": (0.2, "seconds between looks for new topics"),
    "flush_period": (1.0, "seconds between forced chunk flushes (SIGKILL loses at most this)"),
    "fsync": (False, "fsync at every flush (survives power loss, costs time)"),
}

_NAMES = {
    "history": {HistoryPolicy.KEEP_LAST: "keep_last", HistoryPolicy.KEEP_ALL: "keep_all"},
    "reliability": {ReliabilityPolicy.RELIABLE: "reliable",
                    ReliabilityPolicy.BEST_EFFORT: "best_effort"},
    "durability": {DurabilityPolicy.VOLATILE: "volatile",
                   DurabilityPolicy.TRANSIENT_LOCAL: "transient_local"},
}


def bag_qos(q: QoSProfile) -> QosProfile:
    """rclpy's QoS of a publisher, as the bag stores it."""
    from rclpy.qos import LivelinessPolicy

    live = {LivelinessPolicy.AUTOMATIC: "automatic",
            LivelinessPolicy.MANUAL_BY_TOPIC: "manual_by_topic"}
    return QosProfile(
        history=_NAMES["history"].get(q.history, "unknown"), depth=q.depth,
        reliability=_NAMES["reliability"].get(q.reliability, "unknown"),
        durability=_NAMES["durability"].get(q.durability, "unknown"),
        deadline_ns=q.deadline.nanoseconds, lifespan_ns=q.lifespan.nanoseconds,
        liveliness=live.get(q.liveliness, "unknown"),
        liveliness_lease_duration_ns=q.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions)


class CrawlerRecorderNode(Node):
    """The recorder."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("crawler_recorder", **kwargs)  # type: ignore[arg-type]
        for name, (default, description) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(
                description=description, read_only=True))
        p = parameter_values(self, PARAMETERS)
        try:
            output = Path(str(p["output"])) if p["output"] else new_bag_path()
        except BagExistsError as e:
            raise ModelError("output", str(e)) from None
        try:
            self.writer = BagWriter(
                output, compression=str(p["compression"]), chunk_size=int(p["chunk_size"]),
                split_size=int(p["split_size"]),
                split_duration_ns=int(float(p["split_duration"]) * 1e9))
        except BagExistsError as e:
            raise ModelError("output", str(e)) from None
        except (ValueError, OSError) as e:
            raise ModelError("output", str(e)) from None
        self.output = output
        self.wanted = {self._resolve(t) for t in p["topics"] if t}  # type: ignore[union-attr]
        self.regex = re.compile(str(p["regex"])) if p["regex"] else None
        self.exclude = {self._resolve(t) for t in p["exclude"] if t}  # type: ignore[union-attr]
        self.exclude_regex = re.compile(str(p["exclude_regex"])) if p["exclude_regex"] else None
        self.fsync = bool(p["fsync"])
        # the node clock is system time unless use_sim_time; reading it directly is cheaper
        sim_time = bool(self.get_parameter("use_sim_time").value)
        self._now_ns = (lambda: self.get_clock().now().nanoseconds) if sim_time \
            else time.time_ns
        self.paused = False
        self.failed: str | None = None
        self.received: dict[str, int] = {}
        self.lost = 0
        self._subs: dict[str, object] = {}
        self._skipped: set[str] = set()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(p["discovery_period"]), self._discover, clock=steady)
        self.create_timer(float(p["flush_period"]), self._flush, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(Trigger, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/resume", self._on_resume)
        self.create_service(Trigger, "~/split", self._on_split)
        self._discover()
        self.get_logger().info(f"recording to {output} ({p['compression']})")

    def _resolve(self, name: str) -> str:
        return self.resolve_topic_name(name)

    def _selected(self, topic: str) -> bool:
        if topic in self.exclude or (self.exclude_regex and self.exclude_regex.search(topic)):
            return False
        return topic in self.wanted or bool(self.regex and self.regex.search(topic))

    # -- discovery ----------------------------------------------------------------------

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or not self._selected(topic):
                continue
            if len(types) != 1:
                self._skip(topic, f"has {len(types)} types {types}")
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher
            self._subscribe(topic, types[0], infos)

    def _skip(self, topic: str, reason: str) -> None:
        self._skipped.add(topic)
        self.get_logger().warn(f"not recording {topic}: {reason}")

    def _subscribe(self, topic: str, type_name: str, infos: Sequence[object]) -> None:
        offered = [i.qos_profile for i in infos]  # type: ignore[attr-defined]
        hashes = {str(_hash(i.topic_type_hash)) for i in infos}  # type: ignore[attr-defined]
        try:
            self.writer.add_topic(topic, type_name, [bag_qos(q) for q in offered],
                                  sorted(hashes)[0] if hashes else "")
            msg_type = message_class(type_name)
        except (MessageDefinitionError, AttributeError, ModuleNotFoundError, ValueError) as e:
            self._skip(topic, str(e))
            return
        # like rosbag2: reliable only if every publisher is; transient-local likewise
        reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
        latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        # a deep reader queue rides out compression and GC pauses at 10k msg/s
        qos = QoSProfile(depth=10000, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                         else DurabilityPolicy.VOLATILE)
        self.received[topic] = 0

        def on_message(data: bytes) -> None:
            self._record(topic, data)

        self._subs[topic] = self.create_subscription(msg_type, topic, on_message, qos,
                                                     raw=True)
        self.get_logger().info(f"recording {topic} [{type_name}]")

    # -- writing ------------------------------------------------------------------------

    def _record(self, topic: str, data: bytes) -> None:
        self.received[topic] += 1
        if self.paused:
            return
        if self.failed:
            self.lost += 1
            return
        try:
            # the EventsExecutor cannot hand over the message info (rclpy raises
            # SystemError), so the publish time is the receive time, as a log time
            self.writer.write(topic, data, self._now_ns())
        except OSError as e:
            self._fail(e)
            self.lost += 1

    def _fail(self, e: OSError) -> None:
        self.failed = f"{e.strerror or e} ({self.output})"
        self.get_logger().error(
            f"cannot write the bag any more: {self.failed}; recording stopped, the node "
            "keeps running; what was flushed before stays readable (crawler-ros repair)")

    def _flush(self) -> None:
        if self.failed:
            return
        try:
            self.writer.flush(fsync=self.fsync)
        except OSError as e:
            self._fail(e)

    # -- services -----------------------------------------------------------------------

    def _on_pause(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self.paused = True
        res.success, res.message = True, "paused"
        return res

    def _on_resume(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self.paused = False
        res.success, res.message = True, "recording"
        return res

    def _on_split(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        if self.failed:
            res.success, res.message = False, f"recording stopped: {self.failed}"
            return res
        try:
            self.writer.split()
        except OSError as e:
            self._fail(e)
            res.success, res.message = False, str(e)
            return res
        res.success, res.message = True, f"now writing {self.writer.info.files[-1].path}"
        return res

    # -- reporting ----------------------------------------------------------------------

    def summary(self) -> str:
        """One line: what was received and written, per topic."""
        written = {t: r.count for t, r in self.writer.info.topics.items()}
        per_topic = ", ".join(f"{t}={written.get(t, 0)}/{n}" for t, n in
                              sorted(self.received.items()))
        lost = f" ({self.lost} lost: {self.failed})" if self.lost else ""
        return (f"recorded {self.writer.message_count} of {sum(self.received.values())} "
                f"received messages on {len(self.received)} topics to {self.output}{lost}: "
                f"{per_topic} (written/received)")

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(
            level=DiagnosticStatus.ERROR if self.failed else DiagnosticStatus.OK,
            name=f"{self.get_name()}: recorder", hardware_id="crawler",
            message=self.failed or ("paused" if self.paused else "recording"),
            values=[KeyValue(key="output", value=str(self.output)),
                    KeyValue(key="messages_written", value=str(self.writer.message_count)),
                    KeyValue(key="messages_lost", value=str(self.lost)),
                    *(KeyValue(key=f"received {t}", value=str(n))
                      for t, n in sorted(self.received.items()))])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diagnostics.publish(msg)

    def close(self) -> None:
        """Finish the bag (summary, index, metadata.yaml) and say what was recorded."""
        try:
            self.writer.close()
        except OSError as e:
            self._fail(e)
        print(f"[crawler_recorder] {self.summary()}", flush=True)


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type`` (raises ValueError for other shapes)."""
    parts = type_name.split("/")
    if len(parts) != 3:
        raise ValueError(f"not a pkg/msg/Type name: {type_name!r}")
    return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])


def _hash(h: object) -> str:
    version = getattr(h, "version", -1)
    value = getattr(h, "value", b"")
    return f"RIHS{version:02d}_{bytes(value).hex()}" if version >= 0 else ""


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``crawler_recorder``."""
    return run_node(CrawlerRecorderNode, args, events=True)


if __name__ == "__main__":
    raise SystemExit(main())
