"""Make an interrupted recording (SIGKILL, power loss) a complete bag again.

Each .mcap file without a summary is read as a stream up to the last complete record; what
was read is written to a new complete file, and the original is kept beside it as
``<file>.broken`` (nothing is deleted). metadata.yaml is then rebuilt from the files.
"""

from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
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


def _topic(channel: Channel, schemas: dict[int, Schema]) -> TopicRecord:
    import yaml

    schema = schemas.get(channel.schema_id)
    qos = [QosProfile(**_flatten(q)) for q in
           (yaml.safe_load(channel.metadata.get("offered_qos_profiles", "[]")) or [])]
    return TopicRecord(channel.topic, schema.name if schema else "", qos,
                       channel.metadata.get("topic_type_hash", ""))


def _salvage(path: Path, out: Path) -> tuple[FileRecord, dict[str, TopicRecord]]:
    """Copy every readable record of ``path`` into a complete file ``out``."""
    record = FileRecord(out.name)
    topics: dict[str, TopicRecord] = {}
    with open(path, "rb") as src, open(out, "xb") as dst:
        writer = Writer(dst, index_types=INDEXES)
        writer.start(profile="ros2", library="crawler_ros repair")
        schemas: dict[int, Schema] = {}
        new_schema: dict[int, int] = {}
        channels: dict[int, tuple[int, str]] = {}
        try:
            for rec in StreamReader(src, validate_crcs=True).records:
                if isinstance(rec, Schema) and rec.id not in schemas:
                    schemas[rec.id] = rec
                    new_schema[rec.id] = writer.register_schema(rec.name, rec.encoding,
                                                                rec.data)
                elif isinstance(rec, Channel) and rec.id not in channels:
                    cid = writer.register_channel(rec.topic, rec.message_encoding,
                                                  new_schema.get(rec.schema_id, 0),
                                                  dict(rec.metadata))
                    channels[rec.id] = (cid, rec.topic)
                    topics.setdefault(rec.topic, _topic(rec, schemas))
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    cid, topic = channels[rec.channel_id]
                    writer.add_message(cid, rec.log_time, rec.data, rec.publish_time,
                                       rec.sequence)
                    record.add(rec.log_time)
                    topics[topic].count += 1
        except Exception:  # noqa: BLE001 - the truncated tail: keep what came before
            pass
        info = BagInfo(topics, [record])
        writer.add_metadata("rosbag2", {"serialized_metadata": info.dump()})
        writer.finish()
    return record, topics


def repair_bag(directory: str | Path) -> list[str]:
    """Repair ``directory`` in place (originals kept as .broken); returns what was done."""
    directory = Path(directory)
    files = sorted(directory.glob("*.mcap"), key=_index)
    if not files:
        raise FileNotFoundError(f"{directory}: no .mcap files")
    report = []
    info = BagInfo()
    for f in files:
        if _complete(f):
            record, topics = _scan(f)
        else:
            broken = f.with_name(f.name + ".broken")
            if broken.exists():
                raise FileExistsError(f"{broken} exists; not overwriting it")
            f.rename(broken)
            record, topics = _salvage(broken, f)
            report.append(f"{f.name}: salvaged {record.count} messages "
                          f"(original kept as {broken.name})")
        info.files.append(record)
        for name, t in topics.items():
            have = info.topics.setdefault(name, TopicRecord(t.name, t.type, t.qos,
                                                            t.type_hash))
            have.count += t.count
    info.write(directory)
    report.append(f"metadata.yaml rebuilt: {sum(f.count for f in info.files)} messages "
                  f"in {len(files)} file(s)")
    return report


def _scan(path: Path) -> tuple[FileRecord, dict[str, TopicRecord]]:
    """File and topic statistics of a complete file."""
    record = FileRecord(path.name)
    topics: dict[str, TopicRecord] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        for cid, ch in summary.channels.items():
            t = topics.setdefault(ch.topic, _topic(ch, summary.schemas))
            t.count += summary.statistics.channel_message_counts.get(cid, 0)
        for _schema, _channel, msg in reader.iter_messages():
            record.add(msg.log_time)
    return record, topics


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
