"""``crawler_recorder``: records topics to a bag (rosbag2 dialect of MCAP) as they come.

Subscriptions are raw (``raw=True``): the bytes are written as they came over DDS, never
deserialized. Topics are discovered as they appear; each is subscribed with QoS compatible
with its publishers, and their offered QoS and type hash go into the bag.
"""

from __future__ import annotations

import re
import shutil
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Unpack

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.topic_endpoint_info import TopicEndpointInfo
from std_srvs.srv import Trigger

from .. import timebase
from ..bag import DEFAULT_LIMITS, BagExistsError, BagWriter, MessageDefinitionError, new_bag_path
from ..parameters import ConfigError
from ..tables import RECORDER
from .message_types import message_class
from .qos import EVENTUAL, for_recording, to_bag
from .runner import NodeOptions, declare, run_node

#: Smallest split sizes: below them a new file every few messages helps nobody.
MIN_SPLIT_SIZE = 1 << 20
MIN_SPLIT_DURATION = 1.0


def _regex(name: str, text: str) -> re.Pattern[str] | None:
    if not text:
        return None
    try:
        return re.compile(text)
    except re.error as e:
        raise ConfigError(name, f"not a regular expression ({e})") from None


class CrawlerRecorderNode(Node):
    """The recorder."""

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__("crawler_recorder", **kwargs)
        p = declare(self, RECORDER)
        # everything is checked before the bag exists: a refused start leaves no file behind
        self.regex = _regex("regex", p.text("regex"))
        self.exclude_regex = _regex("exclude_regex", p.text("exclude_regex"))
        self.wanted = self._names("topics", p.texts("topics"))
        self.exclude = self._names("exclude", p.texts("exclude"))
        split_size, split_duration = p.integer("split_size"), p.number("split_duration")
        if 0 < split_size < MIN_SPLIT_SIZE:
            raise ConfigError("split_size", f"must be 0 (never) or >= {MIN_SPLIT_SIZE} bytes, "
                                            f"got {split_size}")
        if 0 < split_duration < MIN_SPLIT_DURATION:
            raise ConfigError("split_duration", f"must be 0 (never) or >= "
                                                f"{MIN_SPLIT_DURATION:g} s, got "
                                                f"{split_duration:g}")
        if not self.wanted and self.regex is None:
            raise ConfigError("topics", "nothing to record (no topics and no regex)")
        try:
            output = Path(p.text("output")) if p.text("output") else new_bag_path()
        except BagExistsError as e:
            raise ConfigError("output", str(e)) from None
        if output.exists() or output.is_symlink():
            raise ConfigError("output", f"{output} exists; a recording is never overwritten")
        try:
            self.writer = BagWriter(
                output, compression=p.text("compression"), chunk_size=p.integer("chunk_size"),
                split_size=split_size, split_duration_ns=timebase.to_ns(split_duration))
        except (ValueError, OSError) as e:
            if not isinstance(e, FileExistsError) and output.is_dir() and \
                    not output.is_symlink():
                shutil.rmtree(output, ignore_errors=True)  # ours, begun: half a bag
            if isinstance(e, OSError) and e.strerror:
                raise ConfigError("output", f"cannot begin the bag {output}: {e.strerror}"
                                  ) from None
            raise ConfigError("output", str(e)) from None
        self.output = output
        self.fsync = p.flag("fsync")
        # the node clock is system time unless use_sim_time; reading it directly is cheaper
        sim_time = bool(self.get_parameter("use_sim_time").value)
        self._now_ns: Callable[[], int] = (
            (lambda: self.get_clock().now().nanoseconds) if sim_time else time.time_ns)
        self.paused = False
        self.failed: str | None = None
        self.error: OSError | None = None  # what made the bag fail
        self.received: dict[str, int] = {}
        self.paused_count = 0  # received while paused: not recorded, on purpose
        self.too_big = 0  # messages above the reader's limit: a bag must stay readable
        self.lost = 0  # received after the bag failed
        self._subs: dict[str, object] = {}
        self._skipped: set[str] = set()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p.number("discovery_period"), self._discover, clock=steady)
        self.create_timer(p.number("flush_period"), self._flush, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", EVENTUAL)
        self.create_service(Trigger, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/resume", self._on_resume)
        self.create_service(Trigger, "~/split", self._on_split)
        self._discover()
        self.get_logger().info(f"recording to {output} ({p['compression']})")

    def _names(self, param: str, names: Sequence[str]) -> set[str]:
        out = set()
        for t in names:
            if not t:
                continue
            try:
                out.add(self._resolve(t))
            except Exception as e:  # noqa: BLE001 - rclpy's invalid-name errors vary
                raise ConfigError(param, f"{t!r} is not a valid topic name "
                                         f"({str(e).splitlines()[0][:80]})") from None
        return out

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

    def _subscribe(self, topic: str, type_name: str,
                   infos: Sequence[TopicEndpointInfo]) -> None:
        offered = [i.qos_profile for i in infos]
        hashes = {str(_hash(i.topic_type_hash)) for i in infos}
        try:
            # a peer's type name is input: only installed interface types (ament index)
            msg_type = message_class(type_name)
            self.writer.add_topic(topic, type_name, [to_bag(q) for q in offered],
                                  sorted(hashes)[0] if hashes else "")
        except (MessageDefinitionError, ImportError, AttributeError) as e:
            self._skip(topic, str(e))
            return
        except OSError as e:
            self._fail(e)
            return
        qos = for_recording(offered)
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
            self.paused_count += 1
            return
        if self.failed:
            self.lost += 1
            return
        if len(data) > DEFAULT_LIMITS.message:
            self.too_big += 1
            self.get_logger().warn(
                f"not recording a {len(data)}-byte message on {topic}: above the "
                f"{DEFAULT_LIMITS.message}-byte limit of bag readers", throttle_duration_sec=5.0)
            return
        try:
            # the EventsExecutor cannot hand over the message info (rclpy raises
            # SystemError), so the publish time is the receive time, as a log time
            self.writer.write(topic, data, self._now_ns())
        except OSError as e:
            self._fail(e)

    def _fail(self, e: OSError) -> None:
        if self.failed:
            return
        self.error = e
        self.failed = f"{e.strerror or e} ({self.output})"
        self.get_logger().error(
            f"cannot write the bag any more: {self.failed}; recording stopped, the node "
            f"keeps running; {self.writer.durable_count} messages flushed before stay "
            f"readable (crawler-ros repair {self.output})")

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
            self.writer.split(self.fsync)
        except OSError as e:
            self._fail(e)
            res.success, res.message = False, str(e)
            return res
        res.success, res.message = True, f"now writing {self.writer.info.files[-1].path}"
        return res

    # -- reporting ----------------------------------------------------------------------

    def summary(self) -> str:
        """One line: what is durably in the bag (flushed), of what was received, and why
        the rest is not."""
        durable = self.writer.durable_topics
        received = sum(self.received.values())
        per_topic = ", ".join(f"{t}={durable.get(t, 0)}/{n}" for t, n in
                              sorted(self.received.items()))
        missing = received - self.writer.durable_count
        why = []
        if self.paused_count:
            why.append(f"{self.paused_count} while paused")
        if self.too_big:
            why.append(f"{self.too_big} above the message size limit")
        if self.failed:
            why.append(f"{missing - self.paused_count - self.too_big} lost: {self.failed}")
        dropped = f"; not recorded: {missing} ({', '.join(why)})" if missing > 0 else ""
        return (f"recorded {self.writer.durable_count} of {received} received messages on "
                f"{len(self.received)} topics to {self.output}{dropped}: {per_topic} "
                "(recorded/received)")

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(
            level=DiagnosticStatus.ERROR if self.failed else DiagnosticStatus.OK,
            name=f"{self.get_name()}: recorder", hardware_id="crawler",
            message=self.failed or ("paused" if self.paused else "recording"),
            values=[KeyValue(key="output", value=str(self.output)),
                    KeyValue(key="messages_written", value=str(self.writer.message_count)),
                    KeyValue(key="messages_flushed", value=str(self.writer.durable_count)),
                    KeyValue(key="messages_lost", value=str(self.lost)),
                    *(KeyValue(key=f"received {t}", value=str(n))
                      for t, n in sorted(self.received.items()))])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diagnostics.publish(msg)

    def close(self) -> None:
        """Finish the bag (summary, index, metadata.yaml) and say what was recorded."""
        if not self.failed:
            try:
                self.writer.close(self.fsync)
            except OSError as e:
                self._fail(e)
        print(f"[crawler_recorder] {self.summary()}", flush=True)


def _hash(h: object) -> str:
    version = getattr(h, "version", -1)
    value = getattr(h, "value", b"")
    return f"RIHS{version:02d}_{bytes(value).hex()}" if version >= 0 else ""


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``crawler_recorder``."""
    return run_node(CrawlerRecorderNode, args, events=True, table=RECORDER)


if __name__ == "__main__":
    raise SystemExit(main())
