"""``metadata.yaml`` (rosbag2 bag metadata, version 9) from per-file statistics."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .qos import QosProfile

VERSION = 9
ROS_DISTRO = "jazzy"


@dataclass
class TopicRecord:
    """A topic of the bag, with what rosbag2 keeps about it."""

    name: str
    type: str
    qos: list[QosProfile]
    type_hash: str
    count: int = 0


@dataclass
class FileRecord:
    """One .mcap file of the bag."""

    path: str
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0

    def add(self, t: int) -> None:
        """Account for one message at log time ``t``."""
        self.count += 1
        if self.start_ns is None or t < self.start_ns:
            self.start_ns = t
        if self.end_ns is None or t > self.end_ns:
            self.end_ns = t


@dataclass
class BagInfo:
    """Everything metadata.yaml says."""

    topics: dict[str, TopicRecord] = field(default_factory=dict)
    files: list[FileRecord] = field(default_factory=list)

    def as_dict(self) -> dict[str, object]:
        """The ``rosbag2_bagfile_information`` mapping."""
        starts = [f.start_ns for f in self.files if f.start_ns is not None]
        ends = [f.end_ns for f in self.files if f.end_ns is not None]
        start = min(starts) if starts else 0
        duration = (max(ends) - start) if ends else 0
        return {
            "version": VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(f.count for f in self.files),
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": [q.as_dict() for q in t.qos],
                                    "type_description_hash": t.type_hash},
                 "message_count": t.count}
                for t in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f.path for f in self.files],
            "files": [{"path": f.path,
                       "starting_time": {"nanoseconds_since_epoch": f.start_ns or 0},
                       "duration": {"nanoseconds": (f.end_ns or 0) - (f.start_ns or 0)},
                       "message_count": f.count} for f in self.files],
            "custom_data": {},
            "ros_distro": ROS_DISTRO,
        }

    def dump(self) -> str:
        """The serialized metadata, as in the MCAP ``rosbag2`` metadata record."""
        return yaml.safe_dump(self.as_dict(), sort_keys=False)

    def write(self, directory: Path) -> None:
        """Write ``metadata.yaml`` atomically (a crash never leaves half a file)."""
        text = yaml.safe_dump({"rosbag2_bagfile_information": self.as_dict()}, sort_keys=False)
        tmp = directory / "metadata.yaml.tmp"
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(directory / "metadata.yaml")
