"""The main job as a user meets it: ``crawler-ros demo`` end to end, checked from outside."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from ros_helpers import ros_env  # noqa: E402
from test_recorder import doctor, metadata_counts, read_with_rosbags  # noqa: E402


def test_demo_writes_a_bag_a_plot_and_a_summary(domain: int, tmp_path: Path) -> None:
    out = tmp_path / "runs" / "demo"
    res = subprocess.run([str(Path(sys.executable).with_name("crawler-ros")), "demo",
                          "--output", str(out)], capture_output=True, text=True, timeout=120,
                         env=ros_env(domain, tmp_path))
    assert res.returncode == 0, res.stdout + res.stderr
    assert "Traceback" not in res.stderr
    # measured displacement per period equals MODEL.md's closed form, both gaits
    rows = re.findall(r"(backward|forward)\s+displacement per period ([-+.\d]+) \(closed form "
                      r"([-+.\d]+)", res.stdout)
    assert [r[0] for r in rows] == ["backward", "forward"], res.stdout
    for _g, measured, want in rows:
        assert float(measured) == pytest.approx(float(want), abs=1e-6)
    assert "re-simulation deviation 0" in res.stdout
    counts = metadata_counts(out)
    assert read_with_rosbags(out) == {t: n for t, n in counts.items() if n}
    assert counts["/state/legs"] == 1202  # 24 phases of 0.5 s at 100 Hz, plus the start
    assert doctor(out / "demo_0.mcap").returncode == 0
    png = out.with_suffix(".png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 30000
    again = subprocess.run([str(Path(sys.executable).with_name("crawler-ros")), "demo",
                            "--output", str(out)], capture_output=True, text=True, timeout=60,
                           env=ros_env(domain, tmp_path))
    assert again.returncode == 2 and "never overwritten" in again.stderr  # nothing lost
