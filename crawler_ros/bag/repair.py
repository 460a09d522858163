"""Make an interrupted recording (SIGKILL, power loss, full disk) a complete bag again.

Rules, in this order:

- A complete bag (every file has its summary, metadata.yaml readable and naming them) is
  never changed: ``repair`` says so and writes nothing.
- The only copy is never destroyed. Each incomplete file is read as a stream (bounded, as
  every read in ``mcapio``) up to its last complete record, and what was read is written to a
  new file beside it (``<file>.repairing``), fsynced, and only then renamed over the
  original, which is kept as ``<file>.broken`` (a hard link made before the rename). A
  failure at any step (a full disk) removes the partial new file and leaves the bag as it
  was: repair can be run again, on the same disk once there is room, or with ``output`` on
  another disk, where the complete bag is written and the original is not touched at all.
- A rerun after a failed or interrupted repair uses ``<file>.broken`` when it is there (it is
  the original).
- Every QoS dialect the reader reads is read; the channel metadata is copied unchanged.
- metadata.yaml is rebuilt from the files; the one it replaces is kept as
  ``metadata.yaml.orig`` and its ``custom_data`` is carried over.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from mcap.records import Channel, Message, Schema
from mcap.writer import Writer

from .mcapio import DEFAULT_LIMITS, BagError, Limits, is_complete, iter_records, read_summary
from .metadata import BagInfo, FileRecord, TopicRecord, fsync_dir, read_metadata, write_atomic
from .qos import QosError, parse_offered_qos
from .reader import _index
from .writer import INDEXES


def _topic(channel: Channel, schemas: dict[int, Schema]) -> TopicRecord:
    schema = schemas.get(channel.schema_id)
    try:
        qos = parse_offered_qos(channel.metadata.get("offered_qos_profiles", ""))
    except QosError:
        qos = []  # unreadable QoS never costs the messages: the channel keeps its text
    return TopicRecord(channel.topic, schema.name if schema else "", qos,
                       channel.metadata.get("topic_type_hash", ""))


#: A message record's bytes besides its data (opcode, length, channel, sequence, two times).
MESSAGE_OVERHEAD = 31
#: Progress is reported every this many messages.
PROGRESS_EVERY = 512
Progress = Callable[[int], None]


def _salvage(path: Path, out: Path, limits: Limits, on_bytes: Progress | None = None
             ) -> tuple[FileRecord, dict[str, TopicRecord], str]:
    """Copy every readable record of ``path`` into a complete, fsynced file ``out``; also
    returns why reading stopped before the end ('' if it did not). ``on_bytes`` gets the
    bytes of messages copied since its last call, every ``PROGRESS_EVERY`` messages."""
    copied = 0
    record = FileRecord(out.name)
    stopped = ""
    topics: dict[str, TopicRecord] = {}
    with open(out, "xb") as dst:
        writer = Writer(dst, index_types=INDEXES)
        writer.start(profile="ros2", library="crawler_ros repair")
        schemas: dict[int, Schema] = {}
        new_schema: dict[int, int] = {}
        channels: dict[int, tuple[int, str]] = {}
        records = iter_records(path, limits)
        while True:
            try:
                rec = next(records)
            except StopIteration:
                break
            except BagError as e:  # the torn or damaged tail: keep what came before
                stopped = str(e)
                break
            if isinstance(rec, Schema) and rec.id not in schemas:
                schemas[rec.id] = rec
                new_schema[rec.id] = writer.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel) and rec.id not in channels:
                cid = writer.register_channel(rec.topic, rec.message_encoding,
                                              new_schema.get(rec.schema_id, 0),
                                              dict(rec.metadata))
                channels[rec.id] = (cid, rec.topic)
                topics.setdefault(rec.topic, _topic(rec, schemas))
            elif isinstance(rec, Message) and rec.channel_id in channels:
                cid, topic = channels[rec.channel_id]
                writer.add_message(cid, rec.log_time, rec.data, rec.publish_time, rec.sequence)
                record.add(rec.log_time)
                topics[topic].count += 1
                copied += MESSAGE_OVERHEAD + len(rec.data)
                if on_bytes is not None and record.count % PROGRESS_EVERY == 0:
                    on_bytes(copied)
                    copied = 0
        info = BagInfo(topics, [record])
        writer.add_metadata("rosbag2", {"serialized_metadata": info.dump()})
        writer.finish()
        dst.flush()
        os.fsync(dst.fileno())
    return record, topics, stopped


def _scan(path: Path, limits: Limits) -> tuple[FileRecord, dict[str, TopicRecord]]:
    """File and topic statistics of a complete file, from its summary."""
    record = FileRecord(path.name)
    topics: dict[str, TopicRecord] = {}
    summary = read_summary(path, limits)
    stats = summary.statistics
    for cid, ch in summary.channels.items():
        t = topics.setdefault(ch.topic, _topic(ch, summary.schemas))
        t.count += stats.channel_message_counts.get(cid, 0) if stats else 0
    if stats and stats.message_count:
        record.count = stats.message_count
        record.start_ns, record.end_ns = stats.message_start_time, stats.message_end_time
    return record, topics


def _bag_files(directory: Path) -> list[Path]:
    """The bag's .mcap files (and those only a previous repair's .broken copy is left of)."""
    names = {p.name for p in directory.glob("*.mcap") if p.is_file() and not p.is_symlink()}
    names |= {p.name[:-len(".broken")] for p in directory.glob("*.mcap.broken")
              if p.is_file() and not p.is_symlink()}
    return sorted((directory / n for n in names), key=_index)


def _metadata_ok(directory: Path, files: list[Path]) -> bool:
    try:
        return sorted(read_metadata(directory).files) == sorted(files)
    except BagError:
        return False


def repair_bag(directory: str | Path, output: str | Path | None = None,
               limits: Limits = DEFAULT_LIMITS,
               on_progress: Callable[[int, int], None] | None = None) -> list[str]:
    """Repair the bag ``directory`` (in place, or into the new directory ``output``).

    Returns what was done, one line each. OSError (a full disk) or BagError leaves the bag
    as it was; the same call can be made again. ``on_progress(done, total)``: about the
    bytes of the incomplete files read so far, and their size in all.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise BagError(f"{directory}: not a bag directory")
    files = _bag_files(directory)
    if not files:
        raise BagError(f"{directory}: no .mcap files")
    broken = {f: f.with_name(f.name + ".broken") for f in files}
    incomplete = [f for f in files if not f.is_file() or not is_complete(f, limits)]
    if not incomplete and _metadata_ok(directory, files) and output is None:
        return [f"{directory}: the bag is complete; nothing to repair (nothing was changed)"]
    custom: dict[str, str] = {}
    try:
        custom = read_metadata(directory).custom_data
    except BagError:
        pass
    target = Path(output) if output is not None else directory
    if output is not None:
        if target.exists():
            raise BagError(f"{target} exists; the repaired bag goes into a new directory")
        target.mkdir(parents=True)
    report: list[str] = []
    info = BagInfo(custom_data=custom)
    sources = [broken[f] if broken[f].is_file() else f for f in incomplete]
    total = sum(p.stat().st_size for p in sources if p.is_file())
    done = [0]

    def on_bytes(n: int) -> None:
        done[0] += n
        if on_progress is not None:
            on_progress(min(done[0], total), total)
    for f in files:
        source = broken[f] if broken[f].is_file() and f in incomplete else f
        dest = target / f.name
        if f in incomplete:
            tmp = dest.with_name(dest.name + ".repairing")
            tmp.unlink(missing_ok=True)  # a previous run's leftover: never the only copy
            try:
                record, topics, stopped = _salvage(source, tmp, limits, on_bytes)
            except BaseException:
                tmp.unlink(missing_ok=True)
                raise
            record.path = f.name
            if output is None:
                if not broken[f].exists():
                    os.link(f, broken[f])  # the original stays, under its .broken name
                tmp.replace(f)
                fsync_dir(directory)
                kept = f" (original kept as {broken[f].name})"
            else:
                tmp.replace(dest)
                kept = ""
            why = f"; read up to: {stopped}" if stopped else ""
            report.append(f"{f.name}: salvaged {record.count} messages{kept}{why}")
        else:
            record, topics = _scan(f, limits)
            if output is not None:
                _copy(f, dest)
        info.files.append(record)
        for name, t in topics.items():
            have = info.topics.setdefault(name, TopicRecord(t.name, t.type, t.qos,
                                                            t.type_hash))
            have.count += t.count
    meta = target / "metadata.yaml"
    if output is None and meta.exists() and not (target / "metadata.yaml.orig").exists():
        write_atomic(target / "metadata.yaml.orig", meta.read_bytes())
        report.append("previous metadata.yaml kept as metadata.yaml.orig")
    info.write(target, fsync=True)
    report.append(f"{target}/metadata.yaml written: {sum(r.count for r in info.files)} "
                  f"messages in {len(files)} file(s)")
    return report


def _copy(src: Path, dest: Path) -> None:
    """Copy a complete file into the repaired bag (fsynced)."""
    import shutil

    tmp = dest.with_name(dest.name + ".repairing")
    try:
        with open(src, "rb") as a, open(tmp, "xb") as b:
            shutil.copyfileobj(a, b, 1 << 20)
            b.flush()
            os.fsync(b.fileno())
        tmp.replace(dest)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
