"""Read bags (a rosbag2 directory or a bare ``.mcap``), ours or anyone's."""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import yaml
from mcap.reader import make_reader


@dataclass(frozen=True)
class TopicInfo:
    """What a bag holds on one topic."""

    name: str
    type: str
    count: int
    offered_qos_profiles: str
    type_hash: str
    definition: str


@dataclass(frozen=True)
class BagMessage:
    """One recorded message, still serialized."""

    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int


def _index(path: Path) -> int:
    m = re.search(r"_(\d+)\.mcap$", path.name)
    return int(m.group(1)) if m else 0


class BagReader:
    """Messages of a bag in log-time order; ``path`` is a bag directory or an .mcap file."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            meta = self.path / "metadata.yaml"
            if meta.exists():
                info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
                self.files = [self.path / p for p in info["relative_file_paths"]]
            else:
                self.files = sorted(self.path.glob("*.mcap"), key=_index)
        elif self.path.is_file():
            self.files = [self.path]
        else:
            raise FileNotFoundError(f"{self.path}: no such bag or .mcap file")
        if not self.files:
            raise FileNotFoundError(f"{self.path}: no .mcap files")
        self._topics: dict[str, TopicInfo] | None = None
        self.compression: set[str] = set()
        self.start_ns: int | None = None
        self.end_ns: int | None = None

    def topics(self) -> dict[str, TopicInfo]:
        """Topic name -> TopicInfo, from the files' summaries."""
        if self._topics is None:
            counts: dict[str, int] = {}
            found: dict[str, TopicInfo] = {}
            for f in self.files:
                with open(f, "rb") as stream:
                    summary = make_reader(stream).get_summary()
                if summary is None:
                    raise ValueError(f"{f}: no summary (an interrupted recording? try "
                                     "`crawler-ros repair`)")
                stats = summary.statistics
                for cid, ch in summary.channels.items():
                    schema = summary.schemas.get(ch.schema_id)
                    n = stats.channel_message_counts.get(cid, 0) if stats else 0
                    counts[ch.topic] = counts.get(ch.topic, 0) + n
                    found[ch.topic] = TopicInfo(
                        ch.topic, schema.name if schema else "", 0,
                        ch.metadata.get("offered_qos_profiles", ""),
                        ch.metadata.get("topic_type_hash", ""),
                        schema.data.decode() if schema else "")
                for chunk in summary.chunk_indexes:
                    self.compression.add(chunk.compression or "none")
                if stats and stats.message_count:
                    s, e = stats.message_start_time, stats.message_end_time
                    self.start_ns = s if self.start_ns is None else min(self.start_ns, s)
                    self.end_ns = e if self.end_ns is None else max(self.end_ns, e)
            self._topics = {t: TopicInfo(i.name, i.type, counts[t], i.offered_qos_profiles,
                                         i.type_hash, i.definition) for t, i in found.items()}
        return self._topics

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Every message (of ``topics``, if given) in log-time order."""
        wanted = set(topics) if topics is not None else None
        for f in self.files:
            with open(f, "rb") as stream:
                reader = make_reader(stream)
                for schema, channel, msg in reader.iter_messages(
                        topics=list(wanted) if wanted is not None else None,
                        log_time_order=True):
                    yield BagMessage(channel.topic, schema.name if schema else "", msg.data,
                                     msg.log_time, msg.publish_time, msg.sequence)

    def decoded(self, topics: Iterable[str] | None = None) -> Iterator[tuple[BagMessage, object]]:
        """Messages with their decoded form (mcap_ros2's decoder, from the bag's schemas)."""
        from mcap_ros2.decoder import DecoderFactory

        factory = DecoderFactory()
        wanted = set(topics) if topics is not None else None
        for f in self.files:
            with open(f, "rb") as stream:
                reader = make_reader(stream, decoder_factories=[factory])
                for schema, channel, msg, obj in reader.iter_decoded_messages(
                        topics=list(wanted) if wanted is not None else None,
                        log_time_order=True):
                    yield (BagMessage(channel.topic, schema.name if schema else "", msg.data,
                                      msg.log_time, msg.publish_time, msg.sequence), obj)
