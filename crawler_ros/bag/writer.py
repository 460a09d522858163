"""Write a bag directory in the rosbag2 dialect of MCAP.

Per file: header profile ``ros2``; one ``ros2msg`` schema per type with the full definition;
one ``cdr`` channel per topic with ``offered_qos_profiles`` and ``topic_type_hash``; zstd (or
lz4, or no) chunk compression; at the end a ``rosbag2`` metadata record and the summary.
Beside the files, ``metadata.yaml``. Never overwrites: an existing path is refused.

``durable_count`` counts the messages of flushed chunks: those a reader (after ``repair`` if
the process dies) will find. A write error leaves it at what was flushed before.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType, IndexType, Writer

from .. import __version__
from .metadata import BagInfo, FileRecord, TopicRecord
from .msgdefs import message_definition
from .qos import QosProfile, dump_offered_qos

COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
               "none": CompressionType.NONE}
#: mcap's attachment index makes ``pymcap-cli doctor`` complain when there are no attachments
INDEXES = IndexType.ALL & ~IndexType.ATTACHMENT


class BagExistsError(FileExistsError):
    """The output path exists: a recording is never overwritten."""


def new_bag_path(root: str | Path = "runs", prefix: str = "crawler") -> Path:
    """A timestamped bag directory under ``root`` that does not exist yet."""
    from datetime import datetime

    root = Path(root)
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    path = root / f"{prefix}_{stamp}"
    for i in range(1, 1000):  # bounded: another recording in the same second
        if not path.exists():
            return path
        path = root / f"{prefix}_{stamp}_{i}"
    raise BagExistsError(f"no free bag name under {root}")


class BagWriter:
    """A bag being written. Not thread-safe: call it from one thread."""

    def __init__(self, directory: str | Path, compression: str = "zstd",
                 chunk_size: int = 1024 * 1024, split_size: int = 0,
                 split_duration_ns: int = 0) -> None:
        self.directory = Path(directory)
        if compression not in COMPRESSION:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSION)}, "
                             f"got {compression!r}")
        if self.directory.exists():
            raise BagExistsError(f"{self.directory} exists; a recording is never overwritten")
        self.directory.mkdir(parents=True)
        self.compression = compression
        self.chunk_size = chunk_size
        self.split_size = split_size
        self.split_duration_ns = split_duration_ns
        self.info = BagInfo()
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._writer: Writer | None = None
        self._stream: BinaryIO | None = None
        self._file: FileRecord | None = None
        self._since_check = 0
        #: messages in finished files, and in the current file up to its last flush
        self.durable_count = 0
        self.durable_topics: dict[str, int] = {}
        self._durable_files = 0
        self._open_file()

    # -- files ---------------------------------------------------------------------------

    def _open_file(self) -> None:
        index = len(self.info.files)
        name = f"{self.directory.name}_{index}.mcap"
        self._stream = open(self.directory / name, "xb")  # noqa: SIM115 - closed in _close_file
        self._writer = Writer(self._stream, chunk_size=self.chunk_size,
                              compression=COMPRESSION[self.compression], index_types=INDEXES)
        self._writer.start(profile="ros2", library=f"crawler_ros {__version__}")
        self._file = FileRecord(name)
        self.info.files.append(self._file)
        self._channels.clear()
        self._schemas.clear()
        for topic in self.info.topics.values():
            self._register(topic)

    def _close_file(self, fsync: bool = False) -> None:
        assert self._writer is not None and self._stream is not None
        stream, self._stream = self._stream, None
        writer, self._writer = self._writer, None
        try:
            writer.add_metadata("rosbag2", {"serialized_metadata": self.info.dump()})
            writer.finish()
            stream.flush()
            if fsync:
                os.fsync(stream.fileno())
        finally:
            try:
                stream.close()
            except OSError:
                pass  # the error that matters was raised above
        self._durable_files += self._file.count if self._file else 0
        self._mark_durable()

    def split(self, fsync: bool = False) -> None:
        """Finish the current file and go on in a new one."""
        self._close_file(fsync)
        self._open_file()
        self.info.write(self.directory, fsync)

    # -- topics and messages -------------------------------------------------------------

    def _register(self, topic: TopicRecord) -> None:
        assert self._writer is not None
        schema = self._schemas.get(topic.type)
        if schema is None:
            text = message_definition(topic.type)
            schema = self._writer.register_schema(topic.type, "ros2msg", text.encode())
            self._schemas[topic.type] = schema
        self._channels[topic.name] = self._writer.register_channel(
            topic.name, "cdr", schema, {"offered_qos_profiles": dump_offered_qos(topic.qos),
                                        "topic_type_hash": topic.type_hash})

    def add_topic(self, name: str, type_name: str, qos: list[QosProfile] | None = None,
                  type_hash: str = "") -> None:
        """Declare a topic (once); raises MessageDefinitionError if the type is unknown."""
        if name in self.info.topics:
            return
        topic = TopicRecord(name, type_name, list(qos or []), type_hash)
        self._register(topic)
        self.info.topics[name] = topic

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """Append one serialized (CDR) message."""
        assert self._writer is not None and self._file is not None
        if (self.split_duration_ns and self._file.start_ns is not None
                and log_time_ns - self._file.start_ns >= self.split_duration_ns):
            self.split()
        self._writer.add_message(self._channels[topic], log_time_ns, data,
                                 log_time_ns if publish_time_ns is None else publish_time_ns,
                                 sequence)
        self._file.add(log_time_ns)
        self.info.topics[topic].count += 1
        if self.split_size:
            self._since_check += 1
            if self._since_check >= 256:
                self._since_check = 0
                assert self._stream is not None  # open as long as the writer is
                if self._stream.tell() >= self.split_size:
                    self.split()

    def flush(self, fsync: bool = False) -> None:
        """Finish the chunk in progress and hand everything to the OS (and the disk)."""
        assert self._writer is not None and self._stream is not None
        self._writer.flush()  # finishes the chunk, writes it and flushes the stream
        if fsync:
            os.fsync(self._stream.fileno())
        self._mark_durable()

    def _mark_durable(self) -> None:
        self.durable_count = self._durable_files + (
            self._file.count if self._file is not None and self._writer is not None else 0)
        self.durable_topics = {t: r.count for t, r in self.info.topics.items()}

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(f.count for f in self.info.files)

    @property
    def closed(self) -> bool:
        """True once the bag is finished (or its last file failed)."""
        return self._writer is None

    def close(self, fsync: bool = False) -> None:
        """Finish the file (summary, index, rosbag2 record) and write metadata.yaml."""
        if self._writer is None:
            return
        self._close_file(fsync)
        self.info.write(self.directory, fsync)
