"""Make an interrupted recording (SIGKILL, power loss) a complete bag again.

Each .mcap file without a summary is read as a stream up to the last complete record; what
was read is written to a new complete file, and the original is kept beside it as
``<file>.broken`` (nothing is deleted). metadata.yaml is then rebuilt from the files.
"""

from __future__ import annotations

from pathlib import Path

from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Channel, Message, Schema
from mcap.writer import Writer

from .metadata import BagInfo, FileRecord, TopicRecord
from .qos import QosProfile
from .reader import _index
from .writer import INDEXES


def _complete(path: Path) -> bool:
    try:
        with open(path, "rb") as stream:
            return make_reader(stream).get_summary() is not None
    except Exception:  # noqa: BLE001 - any parse failure means: not complete
        return False


def _salvage(path: Path, out: Path) -> int:
    """Copy every readable record of ``path`` into a complete file ``out``."""
    count = 0
    with open(path, "rb") as src, open(out, "xb") as dst:
        writer = Writer(dst, index_types=INDEXES)
        writer.start(profile="ros2", library="crawler_ros repair")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        try:
            for record in NonSeekingReader(src, validate_crcs=True).records():
                if isinstance(record, Schema) and record.id not in schemas:
                    schemas[record.id] = writer.register_schema(record.name, record.encoding,
                                                                record.data)
                elif isinstance(record, Channel) and record.id not in channels:
                    channels[record.id] = writer.register_channel(
                        record.topic, record.message_encoding,
                        schemas.get(record.schema_id, 0), dict(record.metadata))
                elif isinstance(record, Message) and record.channel_id in channels:
                    writer.add_message(channels[record.channel_id], record.log_time,
                                       record.data, record.publish_time, record.sequence)
                    count += 1
        except Exception:  # noqa: BLE001 - the truncated tail: keep what came before
            pass
        writer.finish()
    return count


def repair_bag(directory: str | Path) -> list[str]:
    """Repair ``directory`` in place (originals kept as .broken); returns what was done."""
    import yaml

    directory = Path(directory)
    files = sorted(directory.glob("*.mcap"), key=_index)
    if not files:
        raise FileNotFoundError(f"{directory}: no .mcap files")
    report = []
    for f in files:
        if _complete(f):
            continue
        broken = f.with_name(f.name + ".broken")
        if broken.exists():
            raise FileExistsError(f"{broken} exists; not overwriting it")
        f.rename(broken)
        n = _salvage(broken, f)
        report.append(f"{f.name}: salvaged {n} messages (original kept as {broken.name})")
    info = BagInfo()
    for f in files:
        record = FileRecord(f.name)
        with open(f, "rb") as stream:
            reader = make_reader(stream)
            summary = reader.get_summary()
            assert summary is not None
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                qos = [QosProfile(**_flatten(q)) for q in
                       (yaml.safe_load(ch.metadata.get("offered_qos_profiles", "[]")) or [])]
                topic = info.topics.setdefault(ch.topic, TopicRecord(
                    ch.topic, schema.name if schema else "", qos,
                    ch.metadata.get("topic_type_hash", "")))
                n = summary.statistics.channel_message_counts.get(cid, 0)
                topic.count += n
            for _schema, _channel, msg in reader.iter_messages():
                record.add(msg.log_time)
        info.files.append(record)
    info.write(directory)
    report.append(f"metadata.yaml rebuilt: {sum(f.count for f in info.files)} messages "
                  f"in {len(files)} file(s)")
    return report


def _flatten(q: dict[str, object]) -> dict[str, object]:
    """A rosbag2 QoS dict (v9) back into QosProfile's fields."""
    def ns(d: object) -> int:
        assert isinstance(d, dict)
        return int(d["sec"]) * 1_000_000_000 + int(d["nsec"])

    return {"history": q["history"], "depth": q["depth"], "reliability": q["reliability"],
            "durability": q["durability"], "deadline_ns": ns(q["deadline"]),
            "lifespan_ns": ns(q["lifespan"]), "liveliness": q["liveliness"],
            "liveliness_lease_duration_ns": ns(q["liveliness_lease_duration"]),
            "avoid_ros_namespace_conventions": q["avoid_ros_namespace_conventions"]}
