"""Read bags (a rosbag2 directory or a bare ``.mcap``), ours or anyone's, as hostile input.

Every byte goes through ``mcapio`` (bounded, CRC-checked, streamed); metadata.yaml through
``metadata.read_metadata`` (files inside the bag only, each once). Errors are one-line
``BagError`` (a ValueError); an interrupted recording is ``IncompleteBagError``, whose text
says how to complete it.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

from mcap.records import Channel, Message, Schema

from .mcapio import (
    DEFAULT_LIMITS,
    BagError,
    IncompleteBagError,
    Limits,
    iter_records,
    read_summary,
)
from .metadata import plain_file, read_metadata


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


def incomplete_hint(bag: Path) -> str:
    """The one line for a bag whose recording was interrupted."""
    return (f"the bag is incomplete (the recorder was killed?): `crawler-ros repair {bag}` "
            "completes it")


class BagReader:
    """Messages of a bag in file order (log-time order within each chunk; our recorder and
    rosbag2 write in log-time order); ``path`` is a bag directory or an .mcap file."""

    def __init__(self, path: str | Path, limits: Limits = DEFAULT_LIMITS) -> None:
        self.path = Path(path)
        self.limits = limits
        self.custom_data: dict[str, str] = {}
        if self.path.is_dir():
            meta_path = self.path / "metadata.yaml"
            if meta_path.exists() or meta_path.is_symlink():
                meta = read_metadata(self.path)
                self.files = meta.files
                self.custom_data = meta.custom_data
            else:  # an interrupted recording, or a directory of .mcap files
                self.files = sorted((plain_file(self.path, p.name)
                                     for p in self.path.glob("*.mcap")), key=_index)
        elif self.path.is_file():
            self.files = [self.path]
        else:
            raise BagError(f"{self.path}: no such bag or .mcap file")
        if not self.files:
            raise BagError(f"{self.path}: no .mcap files")
        self._topics: dict[str, TopicInfo] | None = None
        self.compression: set[str] = set()
        self.start_ns: int | None = None
        self.end_ns: int | None = None

    def topics(self) -> dict[str, TopicInfo]:
        """Topic name -> TopicInfo, from the files' summaries.

        IncompleteBagError (with the repair hint) if a file has no summary.
        """
        if self._topics is None:
            counts: dict[str, int] = {}
            found: dict[str, TopicInfo] = {}
            for f in self.files:
                try:
                    summary = read_summary(f, self.limits)
                except IncompleteBagError:
                    raise IncompleteBagError(incomplete_hint(self.path)) from None
                stats = summary.statistics
                for cid, ch in summary.channels.items():
                    schema = summary.schemas.get(ch.schema_id)
                    n = stats.channel_message_counts.get(cid, 0) if stats else 0
                    counts[ch.topic] = counts.get(ch.topic, 0) + n
                    found[ch.topic] = TopicInfo(
                        ch.topic, schema.name if schema else "", 0,
                        ch.metadata.get("offered_qos_profiles", ""),
                        ch.metadata.get("topic_type_hash", ""),
                        schema.data.decode("utf-8", "replace") if schema else "")
                for chunk in summary.chunk_indexes:
                    self.compression.add(chunk.compression or "none")
                if stats and stats.message_count:
                    s, e = stats.message_start_time, stats.message_end_time
                    self.start_ns = s if self.start_ns is None else min(self.start_ns, s)
                    self.end_ns = e if self.end_ns is None else max(self.end_ns, e)
            self._topics = {t: TopicInfo(i.name, i.type, counts[t], i.offered_qos_profiles,
                                         i.type_hash, i.definition) for t, i in found.items()}
        return self._topics

    def records(self, topics: Iterable[str] | None = None
                ) -> Iterator[tuple[Schema | None, Channel, Message]]:
        """(schema, channel, message) of every message (of ``topics``, if given).

        IncompleteBagError (with the repair hint) if a file ends before its footer.
        """
        wanted = set(topics) if topics is not None else None
        for f in self.files:
            schemas: dict[int, Schema] = {}
            channels: dict[int, Channel] = {}
            try:
                for rec in iter_records(f, self.limits):
                    if isinstance(rec, Message):
                        ch = channels.get(rec.channel_id)
                        if ch is None:
                            raise BagError(f"{f}: a message on channel {rec.channel_id}, "
                                           "which the file never defines")
                        if wanted is None or ch.topic in wanted:
                            yield schemas.get(ch.schema_id), ch, rec
                    elif isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
            except IncompleteBagError:
                raise IncompleteBagError(incomplete_hint(self.path)) from None

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Every message (of ``topics``, if given), still serialized."""
        for schema, channel, msg in self.records(topics):
            yield BagMessage(channel.topic, schema.name if schema else "", msg.data,
                             msg.log_time, msg.publish_time, msg.sequence)

    def decoded(self, topics: Iterable[str] | None = None
                ) -> Iterator[tuple[BagMessage, SimpleNamespace]]:
        """Messages with their decoded form (mcap_ros2's decoder, from the bag's schemas).

        A decoded message is a ``SimpleNamespace`` with the fields the bag's own schema names:
        whatever the bag says, so every field a caller reads is to be checked.

        BagError naming the topic if a message or its schema cannot be decoded.
        """
        from mcap_ros2.decoder import DecoderFactory

        # schema ids are per file, and mcap_ros2 caches by id: one factory per schema record,
        # kept with the record (an identity key is only valid while the record lives)
        decoders: dict[int, tuple[Schema, Callable[[bytes], SimpleNamespace]]] = {}
        for schema, channel, msg in self.records(topics):
            have = decoders.get(id(schema))
            if have is not None and have[0] is schema:
                decoder = have[1]
            else:
                if schema is None or schema.encoding != "ros2msg" or \
                        channel.message_encoding != "cdr":
                    raise BagError(f"{self.path}: {channel.topic} is not CDR with a ros2msg "
                                   "schema; it cannot be decoded")
                try:
                    made = DecoderFactory().decoder_for("cdr", schema)
                except Exception as e:  # noqa: BLE001 - a hostile schema: any parse error
                    raise BagError(f"{self.path}: the schema of {channel.topic} "
                                   f"({schema.name[:60]}) cannot be parsed ({_why(e)})") from None
                assert made is not None  # None only for another encoding, refused above
                decoder = made
                decoders[id(schema)] = (schema, decoder)
            try:
                obj = decoder(msg.data)
            except Exception as e:  # noqa: BLE001 - hostile bytes: any decoding error
                raise BagError(f"{self.path}: a message on {channel.topic} at log time "
                               f"{msg.log_time} cannot be decoded ({_why(e)})") from None
            yield (BagMessage(channel.topic, schema.name, msg.data, msg.log_time,
                              msg.publish_time, msg.sequence), obj)


def _why(e: BaseException) -> str:
    text = str(e).splitlines()[0] if str(e) else type(e).__name__
    return f"{type(e).__name__}: {text[:100]}"
