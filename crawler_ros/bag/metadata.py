"""``metadata.yaml``: written (rosbag2 bag metadata, version 9) from per-file statistics,
and read, as hostile input, in every version rosbag2 writes.

A bag's metadata names its files; only plain names of files inside the bag directory are
accepted (no separators, no ``..``, no symlink out of it), each file once.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .. import documents
from ..documents import DocumentError, Policy
from .mcapio import BagError
from .qos import QosProfile

VERSION = 9
ROS_DISTRO = "jazzy"
#: Largest metadata.yaml read (rosbag2's for a thousand topics is far below).
MAX_METADATA = 4 << 20
MAX_FILES = 100_000
METADATA = Policy("metadata.yaml", MAX_METADATA, 1_000_000, 64)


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
    custom_data: dict[str, str] = field(default_factory=dict)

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
            "custom_data": dict(self.custom_data),
            "ros_distro": ROS_DISTRO,
        }

    def dump(self) -> str:
        """The serialized metadata, as in the MCAP ``rosbag2`` metadata record."""
        return yaml.safe_dump(self.as_dict(), sort_keys=False)

    def write(self, directory: Path, fsync: bool = False) -> None:
        """Write ``metadata.yaml`` atomically (a crash never leaves half a file)."""
        text = yaml.safe_dump({"rosbag2_bagfile_information": self.as_dict()}, sort_keys=False)
        write_atomic(directory / "metadata.yaml", text.encode(), fsync)


def write_atomic(path: Path, data: bytes, fsync: bool = True) -> None:
    """Write ``path`` through a temporary file beside it, renamed over it at the end."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            if fsync:
                os.fsync(f.fileno())
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if fsync:
        fsync_dir(path.parent)


def fsync_dir(directory: Path) -> None:
    """Make a rename in ``directory`` durable."""
    fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@dataclass(frozen=True)
class Metadata:
    """What a bag's metadata.yaml says that readers use."""

    version: int
    files: list[Path]  # checked: plain names of regular files inside the bag, each once
    topics: dict[str, dict[str, object]]  # name -> topic_metadata mapping
    custom_data: dict[str, str]


def plain_file(directory: Path, name: object) -> Path:
    """``directory / name`` if ``name`` is a plain file name of a regular file inside it."""
    if not isinstance(name, str) or not name or len(name) > 255 or name in (".", "..") \
            or "/" in name or "\\" in name or "\0" in name or name.startswith("~"):
        raise BagError(f"{directory}/metadata.yaml: file {str(name)[:60]!r} is not a plain "
                       "file name inside the bag")
    path = directory / name
    try:
        st = path.lstat()
    except FileNotFoundError:
        raise BagError(f"{directory}/metadata.yaml lists {name}, which is missing") from None
    if stat.S_ISLNK(st.st_mode):
        target = path.resolve()
        if target.parent != directory.resolve():
            raise BagError(f"{directory}: {name} is a symlink out of the bag (refused)")
        st = target.stat()
    if not stat.S_ISREG(st.st_mode):
        raise BagError(f"{directory}: {name} is not a regular file")
    return path


def read_metadata(directory: Path) -> Metadata:
    """Parse ``directory/metadata.yaml`` (any rosbag2 version); BagError if it is unusable."""
    where = f"{directory}/metadata.yaml"
    path = directory / "metadata.yaml"
    try:  # never through a symlink: it could point anywhere (/etc/passwd)
        doc = documents.load(path, METADATA, follow_symlinks=False)
    except OSError as e:
        raise BagError(f"{where}: {e.strerror or e}") from None
    except DocumentError as e:
        raise BagError(f"{where}: {e.reason}") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{where}: no rosbag2_bagfile_information mapping")
    version = info.get("version", 0)
    if isinstance(version, bool) or not isinstance(version, int):
        raise BagError(f"{where}: version {str(version)[:20]!r} is not an integer")
    if info.get("storage_identifier", "mcap") != "mcap":
        raise BagError(f"{where}: storage {str(info.get('storage_identifier'))[:20]!r}, "
                       "only mcap bags are read")
    names = info.get("relative_file_paths")
    if not isinstance(names, list) or not names or len(names) > MAX_FILES:
        raise BagError(f"{where}: relative_file_paths is not a list of files")
    files: list[Path] = []
    for name in names:
        path = plain_file(directory, name)
        if path not in files:  # a file listed twice is one file
            files.append(path)
    topics: dict[str, dict[str, object]] = {}
    listed = info.get("topics_with_message_count") or []
    if isinstance(listed, list):
        for t in listed[:MAX_FILES]:
            meta = t.get("topic_metadata") if isinstance(t, dict) else None
            if isinstance(meta, dict) and isinstance(meta.get("name"), str):
                topics[meta["name"]] = meta
    custom = info.get("custom_data") or {}
    custom = {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}
    return Metadata(version, files, topics, custom)
