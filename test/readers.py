"""Independent readers of our bags (not our code): what the tests compare our output with."""

from __future__ import annotations

from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def read_with_rosbags(path: Path) -> dict[str, int]:
    """Every message of every topic, deserialized by rosbags; counts per topic."""
    counts: dict[str, int] = {}
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts
