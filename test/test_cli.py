"""``crawler-ros simulate`` as a user runs it: a real subprocess on real files."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from crawler_ros.model import Crawler, CrawlerParams, gait_schedule

EXAMPLE = """
crawler:
  stiffness: [1.0, 1.0]
  rest_length: [1.0, 1.0]
  friction_forward: 1.0
  friction_backward: 1.5
initial:
  eps: [0.0, 0.0]
  legs: [0.0, 1.0, 2.0]
schedule:
  - {duration: 5.0, eps_rate: [0.0, -1.0]}
  - repeat: 3
    steps:
      - repeat: 2
        steps:
          - {duration: 5.0, eps_rate: [1.0, 0.0]}
          - {duration: 2.0, eps_rate: [-1.0, 0.5]}
"""

ROOT = Path(__file__).resolve().parents[1]


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).with_name("crawler-ros")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "crawler_ros.cli.main"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=60,
                          cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})


def test_simulate_json_matches_library(tmp_path: Path) -> None:
    path = tmp_path / "run.yaml"
    path.write_text(EXAMPLE)
    out = cli("simulate", str(path), "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    for key in ("time", "legs", "eps", "tension", "regime", "unique", "events", "energy"):
        assert key in r
    c = Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5))
    c.advance((0.0, -1.0), 5.0)
    for _ in range(6):
        c.advance((1.0, 0.0), 5.0)
        c.advance((-1.0, 0.5), 2.0)
    assert r["time"] == c.time == 47.0
    assert r["legs"] == c.legs and r["tension"] == c.tension and r["eps"] == c.eps
    assert r["regime"] == c.regime.code and r["unique"] is True
    assert len(r["events"]) == c.event_count > 0
    assert set(r["events"][0]) == {"time", "leg", "from", "to"}
    assert set(r["energy"]) >= {"stored", "dissipated", "work"}
    assert abs(r["energy"]["stored"] + r["energy"]["dissipated"] - r["energy"]["work"]) < 1e-10


def test_simulate_gait_block_json_file_and_trace(tmp_path: Path) -> None:
    path = tmp_path / "gait.json"
    path.write_text(json.dumps({"crawler": yaml.safe_load(EXAMPLE)["crawler"],
                                "gait": {"name": "backward", "amplitude": 8.0, "periods": 5}}))
    trace = tmp_path / "trace.csv"
    out = cli("simulate", str(path), "--json", "--trace", str(trace))
    assert out.returncode == 0, out.stderr
    c = Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5))
    c.run(gait_schedule("backward", 8.0, 1.0, 5))
    assert json.loads(out.stdout)["legs"] == c.legs
    rows = list(csv.DictReader(trace.open()))
    assert float(rows[0]["time"]) == 0.0 and float(rows[-1]["time"]) == c.time
    assert [float(rows[-1][f"leg_{j}"]) for j in (1, 2, 3)] == c.legs
    times = [float(r["time"]) for r in rows]
    assert times == sorted(times) and len(rows) > 15


def test_simulate_human_summary(tmp_path: Path) -> None:
    path = tmp_path / "run.yaml"
    path.write_text(EXAMPLE)
    out = cli("simulate", str(path))
    assert out.returncode == 0
    assert "displacement" in out.stdout and "energy" in out.stdout


BAD_FILES = [
    ("missing.yaml", None, "No such file"),
    ("bad.yaml", "crawler: [1, 2", "not valid YAML"),
    ("bad.json", "{", "not valid JSON"),
    ("list.yaml", "- 1\n- 2\n", "expected a mapping"),
    ("short.yaml", EXAMPLE.replace("eps_rate: [0.0, -1.0]", "eps_rate: [0.0]"),
     "schedule[0].eps_rate: expected 2 values"),
    ("nan.yaml", EXAMPLE.replace("eps_rate: [0.0, -1.0]", "eps_rate: [.nan, 1]"),
     "schedule[0].eps_rate[0]: must be finite"),
    ("fric.yaml", EXAMPLE.replace("friction_forward: 1.0", "friction_forward: -1"),
     "crawler.friction_forward: must be > 0"),
    ("outside.yaml", EXAMPLE.replace("legs: [0.0, 1.0, 2.0]", "legs: [0.0, 3.0, 4.0]"),
     "outside the stasis domain"),
    ("nested.yaml", EXAMPLE.replace("duration: 2.0", "duration: -2.0"),
     "schedule[1].steps[0].steps[1].duration: must be >= 0"),
    ("key.yaml", EXAMPLE + "extra: 1\n", "unknown key"),
    ("gait.yaml", "gait: {name: moonwalk, amplitude: 1}\n", "unknown gait"),
]


@pytest.mark.parametrize("name,text,message", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_files_exit_nonzero_with_one_line(tmp_path: Path, name: str, text: str | None,
                                              message: str) -> None:
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    out = cli("simulate", str(path), "--json")
    assert out.returncode == 2
    assert out.stdout == ""
    assert "Traceback" not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], out.stderr


# -- hostile and careless inputs (issue 12) --------------------------------------------------

HEADER = EXAMPLE.split("schedule:")[0]


def alias_bomb() -> str:
    """The billion laughs for YAML: 9 levels of 9 aliases, about 1.3 KB."""
    lines = ['a0: &a0 [{duration: 1.0, eps_rate: [1.0, 0.0]}]']
    for i in range(1, 10):
        lines.append(f"a{i}: &a{i} [{', '.join(f'*a{i - 1}' for _ in range(9))}]")
    return "\n".join(lines) + "\nschedule: *a9\n"


def nested(depth: int) -> str:
    text = "{duration: 1.0, eps_rate: [1.0, 0.0]}"
    for _ in range(depth):
        text = "{repeat: 1, steps: [" + text + "]}"
    return HEADER + "schedule: [" + text + "]\n"


HOSTILE = [
    ("bomb.yaml", alias_bomb(), "alias bomb"),
    ("deep.yaml", nested(300), "nested deeper than"),
    ("deep101.yaml", nested(101), "repeats nested more than 100 deep"),
    ("deep.json", None, "nested"),
    ("huge_repeat.yaml", HEADER + "schedule:\n  - repeat: 1000000000000\n    steps: "
     "[{duration: 1.0, eps_rate: [1.0, -1.0]}]\n", "at most 1e+09 per run"),
    ("float_repeat.yaml", HEADER + "schedule:\n  - repeat: 1e12\n    steps: "
     "[{duration: 1.0, eps_rate: [1.0, -1.0]}]\n", "expected a whole number"),
    ("int_key.yaml", HEADER + "schedule:\n  - {1: 2, duration: 1.0}\n", "keys must be names"),
    ("underflow.yaml", EXAMPLE.replace("stiffness: [1.0, 1.0]", "stiffness: [1e-300, 1.0]")
     .replace("rest_length: [1.0, 1.0]", "rest_length: [1e300, 1.0]"), "k/L"),
    ("overflow.yaml", EXAMPLE.replace("stiffness: [1.0, 1.0]", "stiffness: [1.0e300, 1.0]"),
     "results would not be finite"),
    ("rate.yaml", EXAMPLE.replace("eps_rate: [0.0, -1.0]", "eps_rate: [0.0, 1e308]"),
     "results would not be finite"),
    ("long.yaml", EXAMPLE.replace("duration: 5.0, eps_rate: [0.0, -1.0]",
                                  "duration: 1e+200, eps_rate: [0.0, 0.0]"), "above 1e150"),
    ("junk_duration.yaml", EXAMPLE.replace("duration: 2.0", "duration: two"),
     "expected a number"),
    ("quoted.yaml", EXAMPLE.replace("duration: 2.0", "duration: '2e0'"),
     "text, not a number"),
    ("junk_rate.yaml", EXAMPLE.replace("eps_rate: [0.0, -1.0]", "eps_rate: {a: 1}"),
     "expected a number"),
    ("junk_steps.yaml", HEADER + "schedule: 7\n", "expected a list of steps"),
    ("junk_top.yaml", "17\n", "expected a mapping"),
    ("empty.yaml", "", "expected a mapping"),
    ("binary.yaml", None, "not UTF-8"),
    ("junk_gait.yaml", "gait: {name: backward, amplitude: 1, periods: [1]}\n",
     "expected a whole number"),
]


@pytest.mark.parametrize("name,text,message", HOSTILE, ids=[h[0] for h in HOSTILE])
def test_hostile_files_exit_2_with_one_line(tmp_path: Path, name: str, text: str | None,
                                            message: str) -> None:
    path = tmp_path / name
    if name == "deep.json":
        path.write_text('{"schedule": ' + "[" * 5000 + "]" * 5000 + "}")
    elif name == "binary.yaml":
        path.write_bytes(b"schedule: \xff\xfe\x00")
    else:
        path.write_text(text or "")
    out = cli("simulate", str(path), "--json")
    assert out.returncode == 2, out.stderr
    assert out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], out.stderr
    assert "Traceback" not in out.stderr


def strict_json(text: str) -> object:
    def refuse(name: str) -> None:
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_json_is_strict_and_events_are_streamed_in_full(tmp_path: Path) -> None:
    path = tmp_path / "run.yaml"
    path.write_text(EXAMPLE)
    r = strict_json(cli("simulate", str(path), "--json").stdout)
    assert isinstance(r, dict)
    c = Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5))
    c.advance((0.0, -1.0), 5.0)
    for _ in range(6):
        c.advance((1.0, 0.0), 5.0)
        c.advance((-1.0, 0.5), 2.0)
    assert r["events"] == [e.as_dict() for e in c.events]


def test_targets_and_trajectory_schedule_end_on_the_command(tmp_path: Path) -> None:
    path = tmp_path / "cmd.yaml"
    path.write_text(HEADER + """schedule:
  - {targets: [0.5, -0.25], eps_rate_limit: 0.1}
  - trajectory:
      points:
        - {time_from_start: 1.0, positions: [1.0, 1.0]}
        - {time_from_start: 3.0, positions: [-0.75, 0.125]}
""")
    r = strict_json(cli("simulate", str(path), "--json").stdout)
    assert isinstance(r, dict)
    assert r["eps"] == pytest.approx([-0.75, 0.125], abs=1e-12)
    assert r["time"] == pytest.approx(5.0 + 3.0, abs=1e-12)  # 0.5 at 0.1/s, then 3 s


def test_trace_never_overwrites(tmp_path: Path) -> None:
    path = tmp_path / "run.yaml"
    path.write_text(EXAMPLE)
    trace = tmp_path / "trace.csv"
    trace.write_text("keep me\n")
    out = cli("simulate", str(path), "--trace", str(trace))
    assert out.returncode == 2 and "exists; pass --force" in out.stderr
    assert trace.read_text() == "keep me\n"
    target = tmp_path / "target.txt"
    target.write_text("precious\n")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    for extra in ((), ("--force",)):
        out = cli("simulate", str(path), "--trace", str(link), *extra)
        assert out.returncode == 2 and "symbolic link" in out.stderr, out.stderr
        assert target.read_text() == "precious\n"
    out = cli("simulate", str(path), "--trace", str(path), "--force")
    assert out.returncode == 2 and "is the schedule file" in out.stderr
    assert path.read_text() == EXAMPLE
    hard = tmp_path / "hard.csv"
    os.link(path, hard)
    out = cli("simulate", str(path), "--trace", str(hard), "--force")
    assert out.returncode == 2 and "is the schedule file" in out.stderr
    assert path.read_text() == EXAMPLE
    out = cli("simulate", str(path), "--trace", str(trace), "--force")
    assert out.returncode == 0, out.stderr
    assert trace.read_text().startswith("time,eps_1")


def test_ctrl_c_stops_with_a_partial_summary(tmp_path: Path) -> None:
    """SIGINT once the run is under way (its trace has rows): exit 130, a partial summary."""
    import signal
    import time

    path = tmp_path / "long.yaml"
    path.write_text(HEADER + "schedule:\n  - repeat: 100000000\n    steps: "
                    "[{duration: 1.0, eps_rate: [3.0, -3.0]}, "
                    "{duration: 1.0, eps_rate: [-3.0, 3.0]}]\n")
    trace = tmp_path / "trace.csv"
    exe = Path(sys.executable).with_name("crawler-ros")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "crawler_ros.cli.main"]
    proc = subprocess.Popen([*cmd, "simulate", str(path), "--trace", str(trace)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        deadline = time.monotonic() + 60.0
        while not (trace.exists() and trace.stat().st_size > 10000):
            assert proc.poll() is None and time.monotonic() < deadline, "run did not start"
            time.sleep(0.05)  # polling a condition, bounded by the deadline
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "(interrupted)" in out and "displacement" in out
    assert err.strip().splitlines() == [err.strip()] and "interrupted at t =" in err
    assert "Traceback" not in err


def test_without_the_compiled_solver_simulate_says_what_to_install(tmp_path: Path) -> None:
    path = tmp_path / "run.yaml"
    path.write_text(EXAMPLE)
    code = ("import sys; sys.modules['crawler_ros.model._kernel'] = None\n"
            "from crawler_ros.cli.main import main\n"
            f"sys.exit(main(['simulate', {str(path)!r}]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "gcc python3-dev" in lines[0], out.stderr


def test_events_drained_in_batches_are_every_event_in_order() -> None:
    """The spool moves events out of the solver every 4096 intervals: none lost or reordered."""
    import io

    from oracle import OracleCrawler

    from crawler_ros.cli.simulate import EventSpool, result_dict
    from crawler_ros.model.strategies import gait_steps

    params = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    steps = gait_steps("backward", 8.0, 1.0) * 3000
    crawler = Crawler(params)
    spool = EventSpool(crawler)
    drains: list[int] = []
    crawler.run(steps, on_progress=lambda done: (drains.append(done), spool.drain()))
    assert len(drains) >= 3
    out = io.StringIO()
    spool.write_json(result_dict(crawler, (0.0, 1.0, 2.0)), out)
    r = strict_json(out.getvalue())
    oracle = OracleCrawler(params)
    oracle.run(steps)
    assert isinstance(r, dict) and r["event_count"] == oracle.event_count
    want = [e.as_dict() for e in oracle.events]
    assert [(e["leg"], e["from"], e["to"]) for e in r["events"]] == \
        [(e["leg"], e["from"], e["to"]) for e in want]
    assert [e["time"] for e in r["events"]] == pytest.approx([e["time"] for e in want],
                                                             abs=1e-12)


@pytest.mark.parametrize("gait,segments", [("backward", 2), ("lean", 3), ("sawtooth", 1)])
def test_a_schedule_that_moves_nothing_says_what_would(tmp_path: Path, gait: str,
                                                       segments: int) -> None:
    """The hint's amplitude is the threshold: a little above it a leg slides, a little below
    none does (checked by running both, not by the hint's own arithmetic)."""
    def write(amplitude: float) -> Path:
        path = tmp_path / f"{gait}_{amplitude!r}.yaml"
        path.write_text(yaml.safe_dump({
            "crawler": {"stiffness": [1.0] * segments, "rest_length": [1.0] * segments,
                        "friction_forward": 1.0, "friction_backward": 1.5},
            "gait": {"name": gait, "amplitude": amplitude, "periods": 3}}))
        return path

    out = cli("simulate", str(write(0.2)))
    assert out.returncode == 0, out.stderr
    hint = [line for line in out.stdout.splitlines() if line.startswith("hint")]
    assert len(hint) == 1 and "no leg slid" in hint[0], out.stdout
    margin = json.loads(cli("simulate", str(write(0.2)), "--json").stdout)["stasis_margin"]
    assert f"{margin['amplitude']:.4g}" in hint[0] and 0.0 < margin["ratio"] < 1.0
    threshold = margin["amplitude"]
    for factor, moves in ((0.999, False), (1.001, True)):
        run = json.loads(cli("simulate", str(write(threshold * factor)), "--json").stdout)
        assert (run["event_count"] > 0) is moves, (factor, run["event_count"])
        assert ("stasis_margin" in run) is not moves
SETTLER = """
crawler: {stiffness: [1.234, 1.234], rest_length: [1.255, 1.255], friction_forward: 1.0,
          friction_backward: 1.173}
gait: {name: forward, amplitude: 1.236, periods: 100}
"""


def test_simulate_periodic_prints_the_limit_cycle_of_the_repeated_body(tmp_path: Path) -> None:
    """--periodic: the slow settler of docs/model.md, solved in a few periods (its count of
    100 is the most it may play), as text and as JSON; the demo schedule's repeated body is
    its last repeat (the forward gait), played after the backward one; --trace is refused."""
    from crawler_ros.model import closed_forms

    path = tmp_path / "settle.yaml"
    path.write_text(SETTLER)
    out = cli("simulate", str(path), "--periodic", "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert r["orbit_exact"] and r["periodic"] and r["contraction"] == pytest.approx(0.5)
    assert abs(r["displacement_per_period"]) <= 1e-14 * 2.51 and r["events_per_period"] == 4
    assert r["periods_run"] <= 6 and r["max_periods"] == 100 and r["steps_per_period"] == 3
    text = cli("simulate", str(path), "--periodic")
    assert text.returncode == 0, text.stderr
    assert "solved exactly" in text.stdout and "contraction   0.5\n" in text.stdout
    assert "4 per period" in text.stdout
    demo = json.loads(cli("simulate", str(ROOT / "config" / "demo_schedule.yaml"), "--periodic",
                          "--json").stdout)
    assert demo["displacement_per_period"] == pytest.approx(
        closed_forms.displacement("forward", 8.0), abs=1e-12)
    refused = cli("simulate", str(path), "--periodic", "--trace", str(tmp_path / "t.csv"))
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1
    assert "--trace" in refused.stderr and not (tmp_path / "t.csv").exists()
    flat = tmp_path / "flat.yaml"
    flat.write_text(EXAMPLE.split("  - repeat: 3")[0])
    no_repeat = cli("simulate", str(flat), "--periodic")
    assert no_repeat.returncode == 2 and "no repeat" in no_repeat.stderr
