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
