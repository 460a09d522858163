"""Every benchmark measures: its smoke mode (``python -m bench.NAME --smoke``, from the
repository root, a real process) prints each of its figures, and each is plausible
(positive, finite, ratios that are the ratios of the figures beside them, in a sane range);
a benchmark that cannot measure exits non-zero with one line and prints no figure.

The figures themselves are not asserted against speeds: speed is measured, not tested."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import ROOT
from ros_helpers import ros_env

NUMBER = r"[-+]?[\d,]*\.?\d+"


def bench(name: str, *args: str, env: dict[str, str] | None = None,
          timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """``python -m bench.NAME --smoke ARGS`` from the repository root."""
    return subprocess.run([sys.executable, "-m", f"bench.{name}", "--smoke", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT, env=env)


def ok(out: subprocess.CompletedProcess[str]) -> str:
    """The run ended with 0 and wrote nothing on stderr but warnings; its stdout."""
    assert out.returncode == 0, (out.returncode, out.stdout[-3000:], out.stderr[-3000:])
    assert "Traceback" not in out.stderr, out.stderr[-3000:]
    return out.stdout


def figures(line: str) -> list[float]:
    """Every number of a line, in order (thousands separators dropped; the names of
    percentiles, ``p50`` ``p99.9``, are words, not figures)."""
    words = re.sub(r"\bp\d+(\.\d+)?\b", "", line)
    return [float(x.replace(",", "")) for x in re.findall(NUMBER, words)]


def line_of(stdout: str, pattern: str) -> list[float]:
    """The numbers of the one line that matches ``pattern`` (a regular expression, from
    the line's start); the line must be there."""
    found = [line for line in stdout.splitlines() if re.match(pattern, line)]
    assert len(found) == 1, (pattern, stdout)
    return figures(found[0])


def positive(*values: float) -> None:
    for v in values:
        assert math.isfinite(v) and v > 0, values


def ratio(shown: float, a: float, b: float, digits: int) -> None:
    """``shown`` is a / b as printed with ``digits`` decimals."""
    assert abs(shown - a / b) <= 0.6 * 10**-digits + 1e-9 * abs(a / b), (shown, a, b)


def latencies(values: list[float]) -> None:
    """p50 <= p99 <= p99.9 <= max, all positive and below a second."""
    positive(*values)
    assert values == sorted(values) and values[-1] < 1000.0, values


# -- ROS-free benches ------------------------------------------------------------------------

def test_gaits_bench_smoke() -> None:
    out = ok(bench("gaits"))
    rows = [line.split() for line in out.splitlines()[1:]]
    assert [(r[0], r[1]) for r in rows] == [
        ("backward", "open"), ("forward", "open"), ("both_ways", "open"),
        ("both_ways_reverse", "open"), ("lean", "open"), ("backward", "closed"),
        ("forward", "closed")], out
    for r in rows:
        amplitude, disp, stroke, per = (float(x) for x in r[-4:])
        assert amplitude == 8.0
        positive(stroke)
        ratio(per, disp, stroke, 4)
        assert abs(per) <= 1.0  # a displacement of more than the stroke: impossible
        if r[0] in ("backward", "forward"):  # the direction of the gait
            assert (disp < 0) == (r[0] == "backward") and disp != 0, r


def test_solver_bench_smoke() -> None:
    out = ok(bench("solver", timeout=300))
    rows = re.findall(r"^(N=\d \S+(?: \S+)?)\s+(\d+)\s+([\d,]+)\s+([\d,]+)\s+(\S+)\s+(\S+)"
                      r"\s+([\d,]+)( \(>\))?$", out, re.M)
    assert [r[0] for r in rows] == ["N=2 backward", "N=2 random", "N=5 lean (backward)",
                                    "N=5 random"], out
    for _name, count, exact, python, dt, error, ratio_, lower in rows:
        exact_rate, python_rate = (float(x.replace(",", "")) for x in (exact, python))
        positive(int(count), exact_rate, python_rate, float(dt), float(ratio_.replace(",", "")))
        assert exact_rate > python_rate, out  # the compiled kernel against pure Python
        assert float(dt) in (1.0, 0.5, 0.25, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001)
        assert 0 <= float(error) and (lower or float(error) <= 1e-6), out
    paths = [line_of(out, rf"  Crawler.run\({what}\), {ev}")[-1] for what, ev in (
        ("list", "no events"), ("list", "events"), ("Schedule with repeat", "no events"),
        ("Schedule with repeat", "events"))]
    positive(*paths)
    ratio(line_of(out, r"  events cost \(list\)")[0], paths[0], paths[1], 2)
    ratio(line_of(out, r"  events cost \(Schedule\)")[0], paths[2], paths[3], 2)
    ratio(line_of(out, r"  repeat vs flat list")[0], paths[2], paths[0], 2)
    _one, tick, call = line_of(out, r"  one 1 ms tick")
    assert tick > call > 0, out
    events, megabytes, seconds, *_old = line_of(out, r"crawler-ros simulate --json, ")
    assert events == 10_001 and megabytes >= 0, out  # 1,000 periods of the backward gait
    positive(seconds)
    flat, ours, fifth, pure, _x5, five = line_of(out, r"YAML schedule of ")
    assert (flat, fifth) == (2000, 400), out
    positive(ours, pure)
    assert abs(five - 5 * pure) <= 0.051, out
    _two, per_point = line_of(out, r"run_periodic \(backward gait")
    positive(per_point)


def test_sweep_bench_smoke() -> None:
    pytest.importorskip("pyarrow")
    pytest.importorskip("distributed")
    out = ok(bench("sweep", timeout=300))
    sweeps = re.findall(r"^   (atlas|settling|lean N=8)\s+(\d+) points,\s+([\d.]+) "
                        r"intervals/point: ([\d.]+) M intervals/s \(([\d.]+) us/point\)$",
                        out, re.M)
    assert [s[0] for s in sweeps] == ["atlas", "atlas", "settling", "lean N=8"], out
    for _name, points, per, rate, us in sweeps:
        positive(float(points), float(per), float(rate), float(us))
    for kind in (r"     vs median point #\d+", r"     \[old: middle point #\d+"):
        lines = [figures(line) for line in out.splitlines() if re.match(kind, line)]
        assert len(lines) == 4, out
        for (*_counts, single, shown), (_n, _p, _per, rate, _us) in zip(lines, sweeps):
            positive(single)
            assert abs(shown - float(rate) / single) <= 0.01 + 0.02 * shown, (shown, rate)
    swept, _cores, loop, _periods, shown = line_of(out, r"   sweep [\d,]+ points/s on ")
    positive(swept, loop)
    assert abs(shown - swept / loop) <= 0.51, out
    _n, _points, _one, t1, _two, t2, efficiency = line_of(out, r"   lean N=8 +\d+ points: 1 ")
    positive(t1, t2)
    assert 0 < efficiency <= 1.5 and abs(efficiency - t1 / (2 * t2)) <= 0.05, out
    _points, seconds, rate, _m, extrapolated, _from = line_of(out, r"   2,000 points in ")
    positive(rate, extrapolated)
    assert seconds >= 0, out  # printed to 0.1 s
    orbits = [figures(line) for line in out.splitlines()
              if re.match(r"     (iteration|exact) ", line)]
    assert len(orbits) == 6, out  # three sweeps, both ways
    for iteration, exact in zip(orbits[::2], orbits[1::2]):
        positive(*iteration[:2], *exact)
        assert abs(exact[2] - exact[0] / iteration[0]) <= 0.01 + 0.01 * exact[2], out


def test_merge_bench_smoke() -> None:
    out = ok(bench("merge"))
    (points,) = line_of(out, r"wrote [\d,]+ points of synthetic chunks in")[:1]
    (baseline,) = line_of(out, r"peak RSS opening the directory")
    merge = line_of(out, r"peak RSS of the merge: ")
    above = line_of(out, r"merge above baseline: ")
    assert 250_000 <= points <= 300_000, out
    assert 20 < baseline <= merge[0] < 4000, out
    positive(merge[1], merge[2], merge[4])  # seconds, row groups, Arrow MB (disk MB may be 0)
    assert abs(above[0] - (merge[0] - baseline)) <= 1 and above[1] == points, out


def test_gate_bench_smoke() -> None:
    pytest.importorskip("foxglove")
    pytest.importorskip("websockets")
    out = ok(bench("gate", timeout=120))
    rows = [figures(line) for line in out.splitlines()[1:]]
    assert [(r[0], r[1]) for r in rows] == [(200, 1000), (20000, 1000)], out
    for _size, _rate, d_n, count, d_s, g_n, count2, g_s, per in rows:
        assert count == count2 == 200 and 0 < d_n <= count and 0 < g_n <= count, out
        positive(d_s, g_s)
        assert d_s < 60 and g_s < 60
        ratio(per, g_n, d_n, 3)


# -- benches over DDS ------------------------------------------------------------------------

def test_recorder_bench_smoke(domain: int, tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    out = ok(bench("recorder", env=ros_env(domain, tmp_path)))
    count, ours, plain, shown = line_of(out, r"write-only, ")[:4]
    assert count == 20
    positive(ours, plain)
    ratio(shown, plain, ours, 2)
    count, ours, plain, shown = line_of(out, r"read-only, ")[:4]
    assert count == 20
    positive(ours, plain)
    ratio(shown, plain, ours, 2)
    rate, sent, recorded, lost, achieved = line_of(out, r"\s+1,000\s")
    assert rate == 1000 and 0 < recorded <= sent and lost == sent - recorded, out
    assert 0.2 * rate < achieved < 1.2 * rate, out  # paced by the sender: about the offer


@pytest.mark.slow
def test_node_bench_smoke(domain: int, tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    out = ok(bench("node", env=ros_env(domain, tmp_path)))
    (base,) = line_of(out, r"baseline: bare solver ")
    positive(base)
    late = line_of(out, r"baseline: 1 kHz sleep loop, lateness")[1:]
    assert all(math.isfinite(v) and v >= 0 for v in late) and late == sorted(late), out
    for who in ("baseline: rclpy relay", "crawler_sim wall"):
        rate, got, sent, p50, p99, tick, p999, top = line_of(out, who + " 1000 Hz latency")
        assert rate == 1000 and 0 < got <= sent and tick == 1, out
        latencies([p50, p99, p999, top])
    _rtf, _every, ticks, shown = line_of(out, r"sim rtf 0, publish_every 1 ")
    positive(ticks)
    ratio(shown, ticks, base, 3)
    assert ticks < 1.5 * base, out  # the node cannot tick faster than the bare solver
    (ping,) = line_of(out, r"baseline: rclpy ping-pong, two processes")
    ticks, shown, to_ping = line_of(out, r"lockstep, Python controller")
    positive(ping, ticks)
    ratio(shown, ticks, base, 3)
    ratio(to_ping, ticks, ping, 2)


@pytest.mark.slow
def test_command_memory_bench_smoke(domain: int, tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    out = ok(bench("command_memory", env=ros_env(domain, tmp_path)))
    for mode in ("wall", "lockstep"):
        mb, before, peak, after, kept = line_of(out, rf"crawler_sim {mode} +refusing a ")
        assert mb == 16, out
        positive(before, peak, after)
        assert peak > before and abs(kept - (after - before)) <= 1, out


@pytest.mark.slow
def test_a_node_bench_that_reads_nothing_fails_loudly(domain: int, tmp_path: Path) -> None:
    """The simulator's reports sent elsewhere (a remap): the bench cannot measure its ticks
    and says so in one line, exit 1, instead of printing ``0 ticks/s``."""
    pytest.importorskip("rclpy")
    out = bench("node", "--only", "sim", "--node-args", "-r /diagnostics:=/elsewhere",
                "--report-timeout", "4", env=ros_env(domain, tmp_path))
    assert out.returncode == 1, (out.stdout, out.stderr)
    assert out.stderr.strip() == ("bench.node: no measurement of sim ticks/s at publish_every "
                                  "1: crawler_sim runs but no report of it came on /diagnostics "
                                  "within 4 s"), out.stderr
    assert "sim rtf" not in out.stdout and " 0 ticks/s" not in out.stdout, out.stdout
