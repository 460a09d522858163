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


def read_with_mcap_ros2(path: Path) -> dict[str, int]:
    """Every message of every .mcap file of a bag directory, decoded by mcap_ros2 from the
    file's own schemas; counts per topic."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts: dict[str, int] = {}
    for f in sorted(path.glob("*.mcap")):
        with open(f, "rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _schema, channel, _message, _decoded in reader.iter_decoded_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts
