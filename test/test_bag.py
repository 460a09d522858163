"""The bag layer without ROS: round trips read back by independent readers (mcap's own
stream reader, mcap_ros2, rosbags), the golden bag, repair of hand-truncated and
old-dialect bags, and hostile files (bombs, CRC, traversal), all made in tmp_path (by the
makers of cli_helpers.py).
"""

from __future__ import annotations

import importlib
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from cli_helpers import (
    MAGIC,
    ROOT,
    bomb_bag,
    chunk_of,
    cli,
    digest,
    mcap_file,
    one_line_error,
    string_bag,
    string_cdr,
    string_schema,
    tmpfs,
)
from mcap.records import Channel, DataEnd, Header, Message
from readers import mcap_stream_count, read_with_rosbags

from crawler_ros.bag import (
    BagError,
    BagReader,
    BagWriter,
    IncompleteBagError,
    Limits,
    QosError,
    QosProfile,
    parse_offered_qos,
)
from crawler_ros.bag.mcapio import iter_records, read_summary

DATA = Path(__file__).parent / "data"


# -- round trips ---------------------------------------------------------------------------

@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_round_trip_read_back_by_independent_readers(tmp_path: Path, compression: str) -> None:
    bag = tmp_path / "run"
    sent = string_bag(bag, 300, compression)
    got = list(BagReader(bag).messages())
    assert [m.data for m in got] == sent
    assert [m.log_time_ns for m in got] == [1_000_000_000 + k * 10_000_000 for k in range(300)]
    assert BagReader(bag).topics()["/tick"].count == 300
    assert read_with_rosbags(bag) == {"/tick": 300}
    assert read_with_rosbags(bag / "run_0.mcap") == {"/tick": 300}
    assert mcap_stream_count(bag / "run_0.mcap") == 300
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(bag / "run_0.mcap", "rb") as f:
        texts = [obj.data for *_r, obj in make_reader(
            f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    assert texts == [f"m{k}" for k in range(300)]
    decoded = [obj.data for _m, obj in BagReader(bag).decoded()]
    assert decoded == [f"m{k}" for k in range(300)]


def test_split_files_are_read_in_order(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / "run")
    w.add_topic("/tick", "std_msgs/msg/String")
    for k in range(30):
        if k in (10, 20):
            w.split()
        w.write("/tick", string_cdr(f"m{k}"), k)
    w.close()
    assert [f.name for f in BagReader(tmp_path / "run").files] == [
        "run_0.mcap", "run_1.mcap", "run_2.mcap"]
    assert [m.data for m in BagReader(tmp_path / "run").messages()] == [
        string_cdr(f"m{k}") for k in range(30)]
    assert read_with_rosbags(tmp_path / "run") == {"/tick": 30}


def test_durable_count_is_what_a_reader_finds_after_a_kill(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / "run", chunk_size=1 << 20)
    w.add_topic("/tick", "std_msgs/msg/String")
    for k in range(500):
        w.write("/tick", string_cdr(f"m{k}"), k)
    w.flush()
    for k in range(500, 800):  # written, but in a chunk still in memory: not durable
        w.write("/tick", string_cdr(f"m{k}"), k)
    assert w.message_count == 800 and w.durable_count == 500
    killed = tmp_path / "killed"
    killed.mkdir()
    shutil.copy(tmp_path / "run" / "run_0.mcap", killed / "killed_0.mcap")  # as a kill leaves it
    assert mcap_stream_count(killed / "killed_0.mcap") == 500
    w.close()
    assert w.durable_count == 800


# -- the golden bag ------------------------------------------------------------------------

def test_golden_bag(tmp_path: Path) -> None:
    """A bag written by rosbags (another writer) with a 2-segment run of the simulator."""
    bag = DATA / "golden"
    topics = BagReader(bag).topics()
    assert {t: i.count for t, i in topics.items()} == {
        "/state/legs": 40, "/state/segments": 40, "/state/regime": 40, "/state/events": 11,
        "/state/model": 1}
    assert topics["/state/legs"].type == "sensor_msgs/msg/JointState"
    out = cli("resim", str(bag))
    assert out.returncode == 0, out.stderr
    assert "re-simulated 39 ticks: largest deviation legs 0, tension 0 (ok" in out.stdout
    res = cli("export", str(bag), "--csv", str(tmp_path / "csv"))
    assert res.returncode == 0, res.stderr
    legs = (tmp_path / "csv" / "legs.csv").read_text().splitlines()
    assert legs[0] == ("stamp_ns,position_1,position_2,position_3,velocity_1,velocity_2,"
                       "velocity_3,friction_1,friction_2,friction_3")
    assert len(legs) == 41 and legs[1].startswith("0,0.0,1.0,2.0,")


# -- QoS dialects --------------------------------------------------------------------------

def test_qos_every_dialect() -> None:
    jazzy = [QosProfile(depth=7, reliability="best_effort", durability="transient_local")]
    humble = ("- history: 1\n  depth: 7\n  reliability: 2\n  durability: 1\n"
              "  deadline: {sec: 2147483647, nsec: 4294967295}\n"
              "  lifespan: {sec: 2147483647, nsec: 4294967295}\n  liveliness: 1\n"
              "  liveliness_lease_duration: {sec: 2147483647, nsec: 4294967295}\n"
              "  avoid_ros_namespace_conventions: false\n")
    got = parse_offered_qos(humble)[0]
    assert (got.history, got.depth, got.reliability, got.durability, got.liveliness) == (
        "keep_last", 7, "best_effort", "transient_local", "automatic")
    as_list = [jazzy[0].as_dict()]  # version 9: a YAML list in metadata.yaml
    assert parse_offered_qos(as_list) == jazzy
    assert parse_offered_qos("") == [] and parse_offered_qos("[]") == []
    assert parse_offered_qos("- {}") == [QosProfile()]  # rosbag2's defaults for what is missing
    for bad in ("- history: 9", "- depth: -1", "{a: 1}", "- reliability: sometimes", ":"):
        with pytest.raises(QosError):
            parse_offered_qos(bad)


# -- repair --------------------------------------------------------------------------------

def _killed_bag(tmp_path: Path, name: str = "run", qos_text: str | None = None,
                count: int = 2000) -> Path:
    """A recording cut as SIGKILL leaves it: no summary, no metadata.yaml, a torn tail."""
    bag = tmp_path / name
    w = BagWriter(bag, chunk_size=4096)
    w.add_topic("/tick", "std_msgs/msg/String", [QosProfile()])
    if qos_text is not None:  # an older recorder's channel metadata (Humble integers)
        w._writer._Writer__channels[w._channels["/tick"]].metadata[  # type: ignore
            "offered_qos_profiles"] = qos_text
    for k in range(count):
        w.write("/tick", string_cdr(f"m{k}"), k * 1000)
    w._writer.flush()  # type: ignore[union-attr]
    w._stream.flush()  # type: ignore[union-attr]
    size = (bag / f"{name}_0.mcap").stat().st_size
    os.truncate(bag / f"{name}_0.mcap", size - 100)  # a record torn in half
    (bag / "metadata.yaml").unlink(missing_ok=True)
    return bag


HUMBLE_QOS = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"
              "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
              "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n"
              "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
              "  avoid_ros_namespace_conventions: false")


@pytest.mark.parametrize("qos_text", [None, HUMBLE_QOS])
def test_repair_salvages_every_readable_message(tmp_path: Path, qos_text: str | None) -> None:
    bag = _killed_bag(tmp_path, qos_text=qos_text)
    readable = mcap_stream_count(bag / "run_0.mcap")  # mcap's own reader, on the torn file
    assert readable > 1500
    original = (bag / "run_0.mcap").read_bytes()
    with pytest.raises(IncompleteBagError, match="crawler-ros repair"):
        BagReader(bag).topics()
    out = cli("repair", str(bag))
    assert out.returncode == 0, out.stderr
    assert f"salvaged {readable} messages" in out.stdout
    assert (bag / "run_0.mcap.broken").read_bytes() == original  # the original, kept
    assert read_with_rosbags(bag) == {"/tick": readable}
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == readable
    again = cli("repair", str(bag))  # now complete: nothing changes
    assert again.returncode == 0 and "nothing to repair" in again.stdout


def test_repair_progress_line_when_asked(tmp_path: Path) -> None:
    """``--progress`` without a terminal: a line with the bytes read, at the end all of them
    (the torn file's size, as the source read); by default none."""
    bag = _killed_bag(tmp_path, count=5000)
    size = (bag / "run_0.mcap").stat().st_size
    out = cli("repair", str(bag), "--progress")
    assert out.returncode == 0, out.stderr
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("repair [") and "100.0%" in last and "bytes" in last, out.stderr
    assert f"/{size / 1e3:.3g}k bytes" in last or f"/{size / 1e3:.0f}k bytes" in last, last
    quiet = cli("repair", str(_killed_bag(tmp_path, "again")))
    assert quiet.returncode == 0 and "repair [" not in quiet.stderr


def test_repair_never_changes_a_complete_bag(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    string_bag(bag, 50)
    meta = bag / "metadata.yaml"
    doc = yaml.safe_load(meta.read_text())
    doc["rosbag2_bagfile_information"]["custom_data"] = {"operator": "kept"}
    meta.write_text(yaml.safe_dump(doc))
    before = digest(bag)
    out = cli("repair", str(bag))
    assert out.returncode == 0 and "nothing to repair" in out.stdout, out
    assert digest(bag) == before


def test_repair_keeps_custom_data_and_the_old_metadata(tmp_path: Path) -> None:
    bag = _killed_bag(tmp_path)
    old = {"rosbag2_bagfile_information": {"version": 9, "relative_file_paths": ["run_0.mcap"],
                                           "custom_data": {"operator": "kept"}}}
    (bag / "metadata.yaml").write_text(yaml.safe_dump(old))
    assert cli("repair", str(bag)).returncode == 0
    assert yaml.safe_load((bag / "metadata.yaml.orig").read_text()) == old
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["custom_data"] == {"operator": "kept"}


def test_repair_reruns_after_a_failure_and_reads_an_old_broken_copy(tmp_path: Path) -> None:
    """What the old repair left after a full disk: a 0-byte .mcap beside the .broken one."""
    bag = _killed_bag(tmp_path)
    readable = mcap_stream_count(bag / "run_0.mcap")
    (bag / "run_0.mcap").rename(bag / "run_0.mcap.broken")
    (bag / "run_0.mcap").write_bytes(b"")
    out = cli("repair", str(bag))
    assert out.returncode == 0, out.stderr
    assert read_with_rosbags(bag) == {"/tick": readable}


def test_repair_into_another_directory_leaves_the_bag_alone(tmp_path: Path) -> None:
    bag = _killed_bag(tmp_path)
    readable = mcap_stream_count(bag / "run_0.mcap")
    before = digest(bag)
    out = cli("repair", str(bag), "--output", str(tmp_path / "fixed"))
    assert out.returncode == 0, out.stderr
    assert digest(bag) == before
    assert read_with_rosbags(tmp_path / "fixed") == {"/tick": readable}
    refused = cli("repair", str(bag), "--output", str(tmp_path / "fixed"))
    assert "exists" in one_line_error(refused)


def test_repair_on_a_full_disk_fails_cleanly_and_can_be_rerun(tmp_path: Path) -> None:
    disk = tmp_path / "disk"
    if not tmpfs(disk, "2m"):
        pytest.skip("needs root and mount -t tmpfs for a small full disk")
    try:
        bag = _killed_bag(disk, count=9000)
        assert (bag / "run_0.mcap").stat().st_size > 100_000
        filler = disk / "filler"
        fd = os.open(filler, os.O_WRONLY | os.O_CREAT)
        try:  # fill the disk to the last block
            for _ in range(1000):  # bounded: 2 MiB in 4 KiB blocks
                os.write(fd, b"\0" * 4096)
        except OSError:
            pass
        finally:
            os.close(fd)
        before = digest(bag)
        readable = mcap_stream_count(bag / "run_0.mcap")
        err = one_line_error(cli("repair", str(bag)))
        assert "No space left on device" in err
        assert digest(bag) == before  # the only copy untouched, no leftovers
        fixed = cli("repair", str(bag), "--output", str(tmp_path / "fixed"))
        assert fixed.returncode == 0, fixed.stderr  # on another disk
        assert read_with_rosbags(tmp_path / "fixed") == {"/tick": readable}
        filler.unlink()  # room again: in place now
        out = cli("repair", str(bag))
        assert out.returncode == 0, out.stderr
        assert read_with_rosbags(bag) == {"/tick": readable}
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


# -- bounds --------------------------------------------------------------------------------

def _peak_rss_mb(*args: str) -> tuple[subprocess.CompletedProcess[str], float]:
    """The command's exit and its peak resident memory: VmHWM, the high-water mark of this
    process's own memory (ru_maxrss keeps the parent's across exec: a pytest worker of
    477 MB made every child report at least that)."""
    code = ("import sys; from crawler_ros.cli.main import main; rc = main(sys.argv[1:]);"
            " print(next(int(ln.split()[1]) for ln in open('/proc/self/status')"
            " if ln.startswith('VmHWM:')) / 1024, file=sys.stderr); sys.exit(rc)")
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    lines = out.stderr.strip().splitlines()
    out.stderr = "\n".join(lines[:-1]) + "\n"
    return out, float(lines[-1])


@pytest.mark.parametrize("declared", [1000, 6 << 30, 1 << 40])
def test_decompression_bombs_are_refused_in_bounded_memory(tmp_path: Path,
                                                            declared: int) -> None:
    """1 GiB behind a chunk that declares 1000 bytes, 6 GB or 1 TB."""
    bag = bomb_bag(tmp_path, declared)
    assert (bag / "bomb_0.mcap").stat().st_size < 200_000
    assert "/state/regime" in cli("info", str(bag)).stdout  # its summary is fine
    commands = [["export", str(bag), "--csv", str(tmp_path / "csv")]]
    if declared == 1000:  # the rest read chunks the same way: once is enough for them
        commands += [["resim", str(bag)], ["repair", str(bag), "--output",
                                           str(tmp_path / "fixed")]]
    for args in commands:
        out, peak = _peak_rss_mb(*args)
        if args[0] == "repair":  # complete by its summary: copied as it is, streamed
            assert out.returncode == 0, out.stderr
        else:
            assert "decompresses to more" in one_line_error(out) or declared != 1000
        assert peak < 400, (args, peak)  # MiB: the bomb would be 1 GiB and more


def test_declared_sizes_are_checked_before_reading(tmp_path: Path) -> None:
    f = tmp_path / "big.mcap"
    # a message record that claims 1 TB, in a 100-byte file
    f.write_bytes(MAGIC + struct.pack("<BQ", 0x05, 1 << 40) + b"\0" * 80)
    with pytest.raises(BagError, match="declares 1099511627776 bytes, more than the limit"):
        list(iter_records(f))
    small = Limits(message=100)
    bag = tmp_path / "run"
    w = BagWriter(bag, compression="none")
    w.add_topic("/tick", "std_msgs/msg/String")
    w.write("/tick", string_cdr("x" * 200), 1)
    w.close()
    with pytest.raises(BagError, match="limit of 122 bytes"):
        list(BagReader(bag, small).messages())


def test_a_modified_chunk_fails_its_crc(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    string_bag(bag, 100, "none", topic="/state/events")
    f = bag / "run_0.mcap"
    raw = bytearray(f.read_bytes())
    at = raw.index(b"m57")
    raw[at:at + 3] = b"m99"  # a forged message, same length
    f.write_bytes(bytes(raw))
    with pytest.raises(BagError, match="fails its CRC check"):
        list(BagReader(bag).messages())
    assert "fails its CRC check" in one_line_error(cli("export", str(bag), "--csv",
                                                       str(tmp_path / "c")))


def test_a_modified_summary_fails_its_crc(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    string_bag(bag, 10, "none")
    f = bag / "run_0.mcap"
    raw = bytearray(f.read_bytes())
    at = raw.rindex(b"/tick")
    raw[at:at + 5] = b"/tock"
    f.write_bytes(bytes(raw))
    with pytest.raises(BagError, match="summary fails its CRC"):
        read_summary(f)


@pytest.mark.parametrize("content,reason", [
    (b"", "an empty file"), (b"garbage" * 10, "not an MCAP file"),
    (MAGIC + b"\x05\x10", "ends inside a record"), (MAGIC, "ends before its footer")])
def test_bad_files_are_one_line(tmp_path: Path, content: bytes, reason: str) -> None:
    f = tmp_path / "x.mcap"
    f.write_bytes(content)
    with pytest.raises(BagError, match=reason):
        list(iter_records(f))
    for command in ("info", "resim"):
        one_line_error(cli(command, str(f)))


def test_a_chunk_that_lies_about_its_size(tmp_path: Path) -> None:
    msg = Message(channel_id=1, log_time=1, data=string_cdr("a"), publish_time=1, sequence=0)
    for declared in (5, 10_000):
        f = mcap_file(tmp_path / f"lie{declared}.mcap", [
            Header("ros2", "x"), string_schema(), Channel(1, "/t", "cdr", {}, 1),
            chunk_of([msg], "zstd", declared=declared), DataEnd(0)])
        with pytest.raises(BagError, match="decompresses to"):
            list(iter_records(f))


def test_the_package_names_load_when_used() -> None:
    """Every public name of crawler_ros.bag comes from its module on first use, and a fresh
    process that imports only bag.qos (as the simulator does) loads no mcap."""
    import crawler_ros.bag as bag

    assert sorted(bag.__all__) == sorted(bag._HOMES)
    for name in bag.__all__:
        assert getattr(bag, name) is getattr(
            importlib.import_module(f"crawler_ros.bag.{bag._HOMES[name]}"), name)
    code = ("import sys, crawler_ros.bag.qos; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'mcap'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, cwd=ROOT)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
