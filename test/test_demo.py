"""The main job as a user meets it: ``crawler-ros demo`` end to end, checked from outside."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from readers import doctor, metadata_counts, read_with_rosbags  # noqa: E402
from ros_helpers import ros_env  # noqa: E402

CRAWLER_ROS = str(Path(sys.executable).with_name("crawler-ros"))


def demo(domain: int, tmp_path: Path, *args: str | Path,
         timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """``crawler-ros demo ARGS`` in a subprocess on the test's domain."""
    return subprocess.run([CRAWLER_ROS, "demo", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=ros_env(domain, tmp_path))


def displacements(stdout: str) -> list[tuple[str, float, str]]:
    """(gait, measured displacement per period, closed form or 'none') of the summary."""
    rows = re.findall(r"^  (\w+)\s+displacement per period ([-+.\d]+) \((?:closed form "
                      r"([-+.\d]+)|no closed form);", stdout, re.M)
    return [(g, float(m), f or "none") for g, m, f in rows]


@pytest.mark.slow
def test_demo_writes_a_bag_a_plot_and_a_summary(domain: int, tmp_path: Path) -> None:
    out = tmp_path / "runs" / "demo"
    res = demo(domain, tmp_path, "--output", out)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "Traceback" not in res.stderr
    # measured displacement per period equals the closed form of docs/model.md, both gaits:
    # backward -max(0, 6 - (4*1.5 - 2)) = -2, forward max(0, 6 - (5 - 1.5)/2) = 4.25
    assert [(g, m) for g, m, _f in displacements(res.stdout)] == [
        ("backward", pytest.approx(-2.0, abs=1e-6)), ("forward", pytest.approx(4.25, abs=1e-6))]
    assert [f for _g, _m, f in displacements(res.stdout)] == ["-2.000000", "+4.250000"]
    assert "re-simulation deviation 0" in res.stdout
    counts = metadata_counts(out)
    assert read_with_rosbags(out) == {t: n for t, n in counts.items() if n}
    assert counts["/state/legs"] == 1202  # 24 phases of 0.5 s at 100 Hz, plus the start
    assert doctor(out / "demo_0.mcap").returncode == 0
    png = out.with_suffix(".png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 30000
    before = {p: p.stat().st_mtime_ns for p in (png, out.with_suffix(".gait.yaml"))}
    again = demo(domain, tmp_path, "--output", out, timeout=60)
    assert again.returncode == 2 and "nothing is ever overwritten" in again.stderr  # nothing lost
    assert len(again.stderr.strip().splitlines()) == 1, again.stderr
    assert before == {p: p.stat().st_mtime_ns for p in before}


@pytest.mark.slow
def test_every_segment_count_has_working_default_gaits_and_force_replaces(
        domain: int, tmp_path: Path) -> None:
    out = tmp_path / "n3"
    res = demo(domain, tmp_path, "--segments", "3", "--output", out)
    assert res.returncode == 0, res.stdout + res.stderr
    rows = displacements(res.stdout)
    assert [g for g, _m, _f in rows] == ["lean"] and rows[0][1] < -0.1, res.stdout  # backward
    # N = 1 over the same output: refused, then replaced with --force, said out loud; the
    # sawtooth of amplitude 6 moves max(0, 6 - 2F+/k) = 4 per cycle (docs/model.md)
    assert demo(domain, tmp_path, "--segments", "1", "--output", out).returncode == 2
    res = demo(domain, tmp_path, "--segments", "1", "--output", out, "--force")
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"--force: replacing {out}, {out}.png, {out}.gait.yaml" in res.stderr
    assert [(g, m, f) for g, m, f in displacements(res.stdout)] == [
        ("sawtooth", pytest.approx(4.0, abs=1e-9), "+4.000000")]
    assert metadata_counts(out)["/state/legs"] == 402  # 8 phases of 0.5 s: the new run only


def test_demo_refuses_before_starting_anything(domain: int, tmp_path: Path) -> None:
    out = tmp_path / "x"
    out.with_suffix(".png").write_bytes(b"precious")
    res = demo(domain, tmp_path, "--output", out, timeout=60)
    assert res.returncode == 2 and res.stderr.strip() == (
        f"crawler-ros: error: output: {out}.png exists; nothing is ever overwritten "
        "(--force replaces it)"), res.stderr
    assert out.with_suffix(".png").read_bytes() == b"precious" and not out.exists()
    assert not out.with_suffix(".gait.yaml").exists()
    # --force replaces a bag, never a directory that is not one
    keep = tmp_path / "home"
    (keep / "notes.txt").parent.mkdir()
    (keep / "notes.txt").write_text("mine")
    res = demo(domain, tmp_path, "--output", keep, "--force", timeout=60)
    assert res.returncode == 2 and "not a bag" in res.stderr and (keep / "notes.txt").exists()
    for args, says in ((["--segments", "3", "--gait", "backward"],
                        "'backward' is defined for 2 segments, not 3"),
                       (["--segments", "0"], "--segments: expected 1 to 64, got 0"),
                       (["--amplitude", "nan"], "--amplitude: expected a finite number > 0"),
                       (["--gait", "moonwalk"], "unknown gait 'moonwalk'")):
        res = demo(domain, tmp_path, *args, "--output", tmp_path / "bad", timeout=60)
        assert res.returncode == 2 and says in res.stderr, (args, res.stderr)
        assert len(res.stderr.strip().splitlines()) == 1 and not list(tmp_path.glob("bad*"))


def test_demo_help_says_which_gait_takes_which_n() -> None:
    res = subprocess.run([CRAWLER_ROS, "demo", "--help"], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0
    text = " ".join(res.stdout.split())
    assert "N = 2: backward, forward, both_ways, both_ways_reverse" in text
    assert "any N: sawtooth, lean" in text
    assert "--real-time" in text and "--force" in text


def test_demo_live_waits_for_foxglove_and_serves_the_run(domain: int, tmp_path: Path) -> None:
    """``demo --live``: the address is printed, the run holds until a Foxglove client
    subscribes, the client receives the simulator's states, and the demo ends as usual."""
    pytest.importorskip("foxglove")
    pytest.importorskip("websockets")
    from readers import FoxgloveClient
    from ros_helpers import free_port

    port = free_port()
    out = tmp_path / "live"
    proc = subprocess.Popen([CRAWLER_ROS, "demo", "--live", "--port", str(port), "--periods",
                             "1", "--gait", "backward", "--output", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ros_env(domain, tmp_path))
    fox = None
    try:
        assert proc.stdout is not None
        lines = []
        for _ in range(200):  # bounded: the address comes before the run starts
            line = proc.stdout.readline()
            lines.append(line)
            if line.startswith("live view: ") or not line:
                break
        assert lines[-1].startswith(f"live view: ws://127.0.0.1:{port}"), lines
        fox = FoxgloveClient(f"ws://127.0.0.1:{port}")
        channels = fox.wait(lambda: {c["topic"]: c["id"] for m in fox.ops("advertise")
                                     for c in m["channels"]
                                     if c["topic"] == "/state/legs"} or None)
        assert channels, fox.json[:3]
        fox.send({"op": "subscribe", "subscriptions": [{"id": 1,
                                                        "channelId": channels["/state/legs"]}]})
        # one period of the backward gait: 6 phases of 0.5 s at 100 Hz, in real time
        assert fox.wait(lambda: len(fox.data.get(1, [])) >= 100, timeout=60)
        stdout, stderr = proc.communicate(timeout=90)
    finally:
        if fox is not None:
            fox.close()
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr
    assert [(g, m) for g, m, _f in displacements(stdout)] == [
        ("backward", pytest.approx(-2.0, abs=1e-6))]
