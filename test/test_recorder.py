"""``crawler_recorder`` and ``crawler_replay`` over real DDS; bags read by independent readers."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

import yaml  # noqa: E402
from cli_helpers import bomb_bag, cli, tmpfs  # noqa: E402
from readers import (  # noqa: E402
    TYPESTORE,
    doctor,
    metadata_counts,
    read_with_mcap_ros2,
    read_with_rosbags,
)
from ros_helpers import (  # noqa: E402
    BIN,
    diagnostic,
    fatal_line,
    header_ns,
    received,
    ros_env,
    wait_until,
)
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from crawler_ros.bag import BagReader  # noqa: E402
from crawler_ros.timebase import stamp_ns  # noqa: E402


def drive(client, commands: int = 100) -> None:
    """Publish a few changing commands, each held for two ticks of the simulator (the
    states on state/legs, which ``start_run`` subscribed): it then has events to report."""
    pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
    assert wait_until(lambda: pub.get_subscription_count() > 0, 20.0)
    for k in range(commands):
        pub.publish(Float64MultiArray(data=[[0.0, -4.0], [4.0, 0.0], [-4.0, 4.0]][k // 20 % 3]))
        ticks = client.count("state/legs")
        assert wait_until(lambda ticks=ticks: client.count("state/legs") >= ticks + 2, 10.0)


def start_run(client, launch, bag: Path, rate: float = 200.0, *rec_args: str,
              preexec=None):
    legs = client.subscribe(JointState, "state/legs")
    rec = launch("crawler_recorder", "--ros-args", "-p", f"output:={bag}", *rec_args,
                 preexec=preexec)
    sim = launch("crawler_sim", "--ros-args", "-p", f"rate:={rate}", "-p",
                 "command_timeout:=0.0")
    assert wait_until(lambda: "recording /state/legs" in rec.output, 30.0), rec.output
    assert wait_until(lambda: len(legs) > 10, 30.0)
    return rec, sim, legs


def test_bag_is_read_by_independent_readers(client, launch, tmp_path: Path) -> None:
    bag = tmp_path / "run"
    rec, sim, _legs = start_run(client, launch, bag)
    drive(client)
    assert rec.stop(signal.SIGINT) == 0
    assert "recorded" in rec.output and "Traceback" not in rec.output
    sim.stop()
    declared = metadata_counts(bag)
    assert declared["/state/legs"] > 100 and declared["/state/events"] > 0
    for path in (bag, bag / "run_0.mcap"):  # the bag directory and the bare file
        counts = read_with_rosbags(path)
        assert counts == {t: n for t, n in declared.items() if n}, path
    assert sum(read_with_mcap_ros2(bag).values()) == sum(declared.values())
    out = doctor(bag / "run_0.mcap")
    assert out.returncode == 0 and "passed" in out.stdout, out.stdout
    assert "error" not in out.stdout.lower().replace("errors", "")
    topics = BagReader(bag).topics()
    qos = yaml.safe_load(topics["/state/legs"].offered_qos_profiles)
    # the publisher's offered QoS as discovery reports it (depth is not part of discovery)
    assert qos[0]["reliability"] == "reliable" and qos[0]["durability"] == "volatile"
    assert topics["/state/legs"].type_hash.startswith("RIHS01_")
    assert "MSG: std_msgs/Header" in topics["/state/legs"].definition
    assert "MSG: builtin_interfaces/Time" in topics["/state/legs"].definition
    # the offline tools on the same run
    res = cli("resim", str(bag))
    assert res.returncode == 0 and "largest deviation legs 0," in res.stdout, res.stdout
    info = cli("info", str(bag))
    assert "/state/legs" in info.stdout and "zstd" in info.stdout
    fig = tmp_path / "run.png"
    assert cli("plot", str(bag), "-o", str(fig)).returncode == 0 and fig.stat().st_size > 20000
    assert cli("export", str(bag), "--csv", str(tmp_path / "csv")).returncode == 0
    rows = (tmp_path / "csv" / "legs.csv").read_text().splitlines()
    assert len(rows) == declared["/state/legs"] + 1


def test_existing_output_is_refused(launch, tmp_path: Path) -> None:
    bag = tmp_path / "taken"
    bag.mkdir()
    (bag / "precious.txt").write_text("keep me")
    rec = launch("crawler_recorder", "--ros-args", "-p", f"output:={bag}")
    assert rec.proc.wait(30) == 2
    assert "exists; a recording is never overwritten" in rec.output
    assert [p.name for p in bag.iterdir()] == ["precious.txt"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_finishes_the_bag_cleanly(client, launch, tmp_path: Path, sig: int) -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    bag = tmp_path / "run"
    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    rec, sim, legs = start_run(client, launch, bag, 1000.0)
    # the recorder's own count (ours says nothing of how far it has got on a busy machine)
    assert wait_until(lambda: received(diags, "/state/legs") > 1500, 60.0)
    assert rec.stop(sig) == 0
    sim.stop()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == sum(metadata_counts(bag).values()) > 1000
    assert read_with_rosbags(bag)["/state/legs"] == metadata_counts(bag)["/state/legs"]
    assert doctor(bag / "run_0.mcap").returncode == 0


def flushed(diags: list) -> int:
    """The newest ``messages_flushed`` the recorder reported on /diagnostics (0 if none)."""
    return int(diagnostic(diags, "crawler_recorder", "messages_flushed") or 0)


def test_sigkill_loses_only_what_was_not_flushed_and_repair_completes(client, launch,
                                                                      tmp_path: Path) -> None:
    """What the recorder reported as flushed before a SIGKILL is in the repaired bag.

    (A test client's own count says nothing about how far the recorder has got on a busy
    machine: the promise is about what the recorder flushed.)"""
    from diagnostic_msgs.msg import DiagnosticArray

    bag = tmp_path / "run"
    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    rec, sim, legs = start_run(client, launch, bag, 1000.0, "-p", "flush_period:=0.5")
    assert wait_until(lambda: flushed(diags) > 2000, 60.0)
    reported = flushed(diags)
    rec.proc.send_signal(signal.SIGKILL)
    rec.proc.wait(10)
    sim.stop()
    assert not (bag / "metadata.yaml").exists()
    info = cli("info", str(bag))
    assert info.returncode == 2 and info.stderr.strip().endswith(
        f"`crawler-ros repair {bag}` completes it"), info.stderr
    out = cli("repair", str(bag))
    assert out.returncode == 0, out.stderr
    assert (bag / "run_0.mcap.broken").exists()  # the original is kept
    counts = read_with_rosbags(bag)
    assert sum(counts.values()) >= reported, (counts, reported)
    assert metadata_counts(bag)["/state/legs"] == counts["/state/legs"]
    assert doctor(bag / "run_0.mcap").returncode == 0


def test_full_disk_stops_recording_but_not_the_node(client, launch, tmp_path: Path) -> None:
    """On a 1 MiB tmpfs: the summary counts what is durably in the bag and says what was
    dropped; repair (onto another disk) recovers at least that many."""
    from diagnostic_msgs.msg import DiagnosticArray

    disk = tmp_path / "disk"
    if not tmpfs(disk, "1m"):
        pytest.skip("needs root and mount -t tmpfs for a small full disk")
    try:
        bag = disk / "run"
        diags = client.subscribe(DiagnosticArray, "/diagnostics")
        rec, sim, legs = start_run(client, launch, bag, 1000.0, "-p", "compression:=none",
                                   "-p", "chunk_size:=32768", "-p", "flush_period:=0.2")
        assert wait_until(lambda: "cannot write the bag any more" in rec.output, 60.0), \
            rec.output
        assert rec.alive()
        assert wait_until(lambda: any(s.level == s.ERROR and "recorder" in s.name
                                      for m in list(diags) for s in m.status), 10.0)
        assert rec.stop(signal.SIGINT) == 0
        sim.stop()
        assert "Traceback" not in rec.output
        m = re.search(r"recorded (\d+) of (\d+) received messages .*; not recorded: (\d+) "
                      r"\((\d+) lost: No space left on device", rec.output)
        assert m, rec.output
        recorded, received, missing, lost = map(int, m.groups())
        assert recorded > 100 and missing == received - recorded and lost == missing
        fixed = tmp_path / "fixed"
        out = cli("repair", str(bag), "--output", str(fixed))
        assert out.returncode == 0, out.stderr
        assert sum(read_with_rosbags(fixed).values()) >= recorded
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


def test_split_pause_resume_services(client, launch, tmp_path: Path) -> None:
    bag = tmp_path / "run"
    rec, sim, legs = start_run(client, launch, bag)
    assert client.call(Trigger, "/crawler_recorder/split", Trigger.Request()).success
    seen = len(legs)
    assert wait_until(lambda: len(legs) > seen + 50, 30.0)  # states for the second file
    assert client.call(Trigger, "/crawler_recorder/pause", Trigger.Request()).success
    # the pause itself: a gap of wall time in the bag, 0.5 s by the simulator's stamps (wall
    # mode: its wall clock), however slowly they reach this process, and 0.5 s of this
    # process's time since the recorder answered (a lagging client catches up on the stamps
    # faster than that: the bag's gap, between the recorder's answers, was 0.39 s)
    paused, since = header_ns(legs[-1]), time.monotonic()
    assert wait_until(lambda: header_ns(legs[-1]) >= paused + 500_000_000
                      and time.monotonic() - since >= 0.5, 30.0)
    assert client.call(Trigger, "/crawler_recorder/resume", Trigger.Request()).success
    seen = len(legs)
    assert wait_until(lambda: len(legs) > seen + 50, 30.0)
    assert rec.stop() == 0
    sim.stop()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["run_0.mcap", "run_1.mcap"]
    assert sum(read_with_rosbags(bag).values()) == meta["message_count"]
    stamps = [m.log_time_ns for m in BagReader(bag).messages(["/state/legs"])]
    gaps = [(b - a) * 1e-9 for a, b in zip(stamps, stamps[1:])]
    assert max(gaps) >= 0.4  # the pause


def test_replay_of_a_bag_written_by_rosbags_and_rerecorded(client, launch,
                                                           tmp_path: Path) -> None:
    """A file our code did not write: rosbags' own writer. Replayed, re-recorded: same bytes."""
    import numpy as np
    from rosbags.rosbag2 import StoragePlugin, Writer

    src = tmp_path / "theirs"
    js = TYPESTORE.types["sensor_msgs/msg/JointState"]
    header, stamp = TYPESTORE.types["std_msgs/msg/Header"], TYPESTORE.types[
        "builtin_interfaces/msg/Time"]
    string = TYPESTORE.types["std_msgs/msg/String"]
    sent: dict[str, list[bytes]] = {"/state/legs": [], "/state/regime": []}
    with Writer(src, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        legs_c = w.add_connection("/state/legs", "sensor_msgs/msg/JointState",
                                  typestore=TYPESTORE)
        reg_c = w.add_connection("/state/regime", "std_msgs/msg/String", typestore=TYPESTORE)
        for k in range(60):
            t = 1_000_000_000 + k * 10_000_000
            m = js(header=header(stamp=stamp(sec=1, nanosec=k * 10_000_000), frame_id="world"),
                   name=["leg_1", "leg_2"], position=np.array([0.01 * k, 1.0]),
                   velocity=np.array([1.0, 0.0]), effort=np.array([-1.0, 0.0]))
            data = bytes(TYPESTORE.serialize_cdr(m, "sensor_msgs/msg/JointState"))
            w.write(legs_c, t, data)
            sent["/state/legs"].append(data)
            r = bytes(TYPESTORE.serialize_cdr(string(data="0+" if k % 2 else "00"),
                                              "std_msgs/msg/String"))
            w.write(reg_c, t, r)
            sent["/state/regime"].append(r)
    again = tmp_path / "again"
    from diagnostic_msgs.msg import DiagnosticArray

    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    rec = launch("crawler_recorder", "--ros-args", "-p", f"output:={again}", "-p",
                 "topics:=['/replayed/legs', '/state/regime']")
    play = launch("crawler_replay", "--ros-args", "-p", f"bag:={src}", "-p", "rate:=2.0",
                  "-p", "remap:=['/state/legs:=/replayed/legs']",
                  "-p", "wait_for_subscribers:=20.0")
    # the recorder subscribes once it sees the publishers; replay waits for it
    assert play.proc.wait(60) == 0, play.output
    assert "replay finished: 120 messages" in play.output
    assert wait_until(lambda: received(diags, "/replayed/legs") == 60
                      and received(diags, "/state/regime") == 60, 20.0)
    assert rec.stop() == 0
    # same messages: rosbags' serializer pads the CDR to 4 bytes, DDS hands the exact size
    # on, so compare what the bytes say (decoded by rosbags), not the padding
    def decoded(data: list[bytes], msgtype: str) -> list[str]:
        return [repr(TYPESTORE.deserialize_cdr(d, msgtype)) for d in data]

    got = {t: [m.data for m in BagReader(again).messages([t])] for t in
           ("/replayed/legs", "/state/regime")}
    assert decoded(got["/replayed/legs"], "sensor_msgs/msg/JointState") == decoded(
        sent["/state/legs"], "sensor_msgs/msg/JointState")
    assert decoded(got["/state/regime"], "std_msgs/msg/String") == decoded(
        sent["/state/regime"], "std_msgs/msg/String")
    times = [m.log_time_ns for m in BagReader(again).messages(["/replayed/legs"])]
    span = (times[-1] - times[0]) * 1e-9
    assert 0.2 <= span <= 0.45  # 0.59 s of recording played at rate 2


def test_replayed_run_rerecorded_gives_the_same_bytes(client, launch, tmp_path: Path) -> None:
    first = tmp_path / "first"
    rec, sim, _legs = start_run(client, launch, first, 200.0, "-p",
                                "topics:=['state/legs', 'state/segments', 'state/regime']")
    drive(client, 60)
    assert rec.stop() == 0
    sim.stop()
    again = tmp_path / "again"
    from diagnostic_msgs.msg import DiagnosticArray

    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    rec2 = launch("crawler_recorder", "--ros-args", "-p", f"output:={again}", "-p",
                  "topics:=['state/legs', 'state/segments', 'state/regime']", name="rec2")
    play = launch("crawler_replay", "--ros-args", "-p", f"bag:={first}", "-p", "rate:=4.0",
                  "-p", "wait_for_subscribers:=20.0")
    assert play.proc.wait(60) == 0, play.output
    want = metadata_counts(first)
    assert wait_until(lambda: all(received(diags, t) == want[t] for t in want), 20.0)
    assert rec2.stop() == 0
    for topic in ("/state/legs", "/state/segments", "/state/regime"):
        a = [m.data for m in BagReader(first).messages([topic])]
        b = [m.data for m in BagReader(again).messages([topic])]
        assert len(a) > 100 and a == b, topic  # exact bytes, in order
    assert cli("resim", str(again)).returncode == 0


def test_replay_start_offset_clock_and_loop(client, launch, tmp_path: Path) -> None:
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from crawler_ros.bag import BagWriter

    src = tmp_path / "src"
    w = BagWriter(src)
    w.add_topic("/tick", "std_msgs/msg/String")
    payloads = []
    for k in range(20):  # 20 messages, 50 ms apart, from t = 5 s
        data = bytes(TYPESTORE.serialize_cdr(TYPESTORE.types["std_msgs/msg/String"](
            data=f"m{k}"), "std_msgs/msg/String"))
        w.write("/tick", data, 5_000_000_000 + k * 50_000_000)
        payloads.append(data)
    w.close()
    ticks = client.subscribe(String, "/tick")
    clocks = client.subscribe(Clock, "/clock")
    play = launch("crawler_replay", "--ros-args", "-p", f"bag:={src}", "-p",
                  "start_offset:=0.5", "-p", "publish_clock:=true", "-p",
                  "wait_for_subscribers:=20.0")
    assert play.proc.wait(30) == 0, play.output
    assert wait_until(lambda: len(ticks) >= 10 and len(clocks) >= 10, 10.0)
    assert [m.data for m in ticks] == [f"m{k}" for k in range(10, 20)]  # from 0.5 s in
    stamps = [stamp_ns(c.clock) for c in clocks]
    assert stamps[0] == 5_500_000_000 and stamps[-1] == 5_950_000_000  # recorded log times
    loop = launch("crawler_replay", "--ros-args", "-p", f"bag:={src}", "-p", "loop:=true",
                  "-p", "rate:=10.0", name="loop")
    assert wait_until(lambda: len(ticks) >= 10 + 50, 30.0)  # more than twice round
    assert loop.alive()
    assert loop.stop() == 0


def test_replay_delivers_the_tail_under_load(client, launch, tmp_path: Path) -> None:
    """Every message, the last included, reaches a reliable subscriber before replay exits."""
    from std_msgs.msg import String

    from crawler_ros.bag import BagWriter

    src = tmp_path / "src"
    w = BagWriter(src)
    w.add_topic("/tick", "std_msgs/msg/String")
    for k in range(500):  # 500 messages in 50 ms: a burst at the end of the run
        w.write("/tick", bytes(TYPESTORE.serialize_cdr(TYPESTORE.types["std_msgs/msg/String"](
            data=f"m{k}"), "std_msgs/msg/String")), k * 100_000)
    w.close()
    ticks = client.subscribe(String, "/tick", depth=1000)
    play = launch("crawler_replay", "--ros-args", "-p", f"bag:={src}", "-p",
                  "wait_for_subscribers:=20.0")
    assert play.proc.wait(60) == 0, play.output
    # the replay has exited: everything it published was acknowledged by our reader
    assert wait_until(lambda: len(ticks) == 500, 5.0)
    assert [m.data for m in ticks] == [f"m{k}" for k in range(500)]
    assert "Traceback" not in play.output and "__del__" not in play.output


def _node_run(script: str, args: list[str], domain: int, tmp_path: Path,
              cwd: Path | None = None, module: bool = False) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", f"crawler_ros.nodes.{script}"] if module else \
        [str(BIN / script)]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=60,
                          env=ros_env(domain, tmp_path), cwd=cwd or tmp_path)


@pytest.mark.parametrize("script", ["crawler_recorder", "crawler_replay"])
@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_help_starts_nothing(domain, tmp_path: Path, script: str, flag: str) -> None:
    out = _node_run(script, [flag], domain, tmp_path)
    assert out.returncode == 0, out.stderr
    assert f"usage: {script}" in out.stdout and "parameters:" in out.stdout
    assert list(tmp_path.iterdir()) == []  # no runs/ directory, no bag


@pytest.mark.parametrize("script,param", [
    ("crawler_recorder", "flush_period:=0"), ("crawler_recorder", "flush_period:=-1"),
    ("crawler_recorder", "split_duration:=-1"), ("crawler_recorder", "split_duration:=0.01"),
    ("crawler_recorder", "exclude_regex:=("), ("crawler_recorder", "regex:='[a'"),
    ("crawler_recorder", "chunk_size:=abc"), ("crawler_recorder", "compression:=gzip"),
    ("crawler_recorder", "topics:=['bad name!']"),
    ("crawler_replay", "wait_for_subscribers:=true"), ("crawler_replay", "rate:=0"),
    ("crawler_replay", "bag:=/nonexistent")])
def test_bad_parameters_exit_2_in_one_line_before_anything(domain, tmp_path: Path,
                                                           script: str, param: str) -> None:
    bag = tmp_path / "bag"
    extra = ["-p", f"output:={bag}"] if script == "crawler_recorder" else []
    out = _node_run(script, ["--ros-args", *extra, "-p", param], domain, tmp_path)
    assert out.returncode == 2, (out.stdout, out.stderr)
    text = out.stdout + out.stderr
    fatal = fatal_line(text)
    assert "[FATAL]" in fatal and param.split(":=")[0] in fatal, text
    assert not bag.exists()  # validated before the bag was created


def _bag_with_types(path: Path, types: dict[str, str]) -> Path:
    """A bag whose topics claim the given types (schemas as a hostile writer sets them)."""
    from mcap.writer import Writer

    path.mkdir()
    with open(path / "x.mcap", "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="hostile")
        for k, (topic, type_name) in enumerate(types.items()):
            sid = w.register_schema(type_name, "ros2msg", b"string data\n")
            cid = w.register_channel(topic, "cdr", sid, {})
            data = bytes(TYPESTORE.serialize_cdr(TYPESTORE.types["std_msgs/msg/String"](
                data="x"), "std_msgs/msg/String"))
            w.add_message(cid, 1000 + k, data, 1000 + k)
        w.finish()
    return path / "x.mcap"


def test_replay_never_imports_a_module_a_bag_names(domain, tmp_path: Path) -> None:
    """Run as ``python -m`` beside the bag (the working directory first on sys.path), with a
    planted package there: only the real, installed std_msgs/String is played."""
    marker = tmp_path / "ran"
    (tmp_path / "evilpkg" / "msg").mkdir(parents=True)
    for init in ("evilpkg/__init__.py", "evilpkg/msg/__init__.py"):
        (tmp_path / init).write_text(f"open({str(marker)!r}, 'a').write('x')\nclass Evil: pass\n")
    bag = _bag_with_types(tmp_path / "bag", {"/zen": "this", "/evil": "evilpkg/msg/Evil",
                                             "/ok": "std_msgs/msg/String"})
    out = _node_run("replay_node", ["--ros-args", "-p", f"bag:={bag}"], domain, tmp_path,
                    cwd=tmp_path, module=True)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    assert "Beautiful is better than ugly" not in text and not marker.exists()
    assert "not playing /zen: type 'this' refused" in text
    assert "not playing /evil: type 'evilpkg/msg/Evil' refused" in text
    assert "replay finished: 1 messages" in text
    only_bad = _bag_with_types(tmp_path / "bad", {"/zen": "this"})
    out = _node_run("crawler_replay", ["--ros-args", "-p", f"bag:={only_bad}"], domain,
                    tmp_path)
    assert out.returncode == 2 and "no topic that can be played" in out.stdout + out.stderr


def test_replay_failure_exits_non_zero_cleanly(domain, tmp_path: Path) -> None:
    """A chunk damaged after the summary: playing fails midway; exit 1, one line."""
    from crawler_ros.bag import BagWriter

    src = tmp_path / "src"
    w = BagWriter(src, compression="none", chunk_size=1024)
    w.add_topic("/tick", "std_msgs/msg/String")
    for k in range(200):
        w.write("/tick", bytes(TYPESTORE.serialize_cdr(TYPESTORE.types["std_msgs/msg/String"](
            data=f"m{k:03d}"), "std_msgs/msg/String")), k * 1_000_000)
    w.close()
    f = src / "src_0.mcap"
    raw = bytearray(f.read_bytes())
    at = raw.index(b"m150")
    raw[at:at + 4] = b"m999"
    f.write_bytes(bytes(raw))
    out = _node_run("crawler_replay", ["--ros-args", "-p", f"bag:={src}"], domain, tmp_path)
    text = out.stdout + out.stderr
    assert out.returncode == 1, text
    assert "replay failed" in text and "fails its CRC check" in text
    assert "Traceback" not in text and "__del__" not in text


def test_replay_of_a_decompression_bomb_is_bounded(domain, tmp_path: Path) -> None:
    """A 50 KB bag whose chunk inflates to 1 GiB: refused while playing, in bounded memory."""
    bag = bomb_bag(tmp_path, 1000)
    code = ("import resource, subprocess, sys; "
            "p = subprocess.run(sys.argv[1:], capture_output=True, text=True, timeout=60); "
            "sys.stdout.write(p.stdout + p.stderr); "
            "print('rc', p.returncode, 'peak_mb', "
            "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss // 1024)")
    out = subprocess.run([sys.executable, "-c", code, str(BIN / "crawler_replay"),
                          "--ros-args", "-p", f"bag:={bag}"], capture_output=True, text=True,
                         timeout=90, env=ros_env(domain, tmp_path))
    m = re.search(r"rc (-?\d+) peak_mb (\d+)", out.stdout)
    assert m, out.stdout + out.stderr
    assert int(m.group(1)) == 1 and "replay failed" in out.stdout, out.stdout
    assert "decompresses to more" in out.stdout and "Traceback" not in out.stdout
    assert int(m.group(2)) < 500  # MiB, against 4.7 GB before
