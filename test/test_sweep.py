"""``crawler-ros sweep``: closed forms, local vs Dask, resume after a kill, bad SPECs.

Every expected displacement is a closed form of docs/model.md written out here, never the sweep's
own code. Processes are real (a process pool, a distributed.LocalCluster on 127.0.0.1, a
killed sweep subprocess); every wait is on a condition and bounded.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

from crawler_ros.cli.main import main as cli_main  # noqa: E402

BASE = """crawler: {stiffness: 1.0, rest_length: 1.0, friction_forward: 1.0,
          friction_backward: 1.5}
gait: {name: backward, amplitude: 6.0, phase_duration: 1.0}
"""


def run_spec(tmp_path: Path, text: str, *args: str, name: str = "out") -> dict[str, list]:
    spec = tmp_path / f"{name}.yaml"
    spec.write_text(text)
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / name), "--no-atlas",
                       *args]) == 0
    return pq.read_table(tmp_path / name / "results.parquet").to_pydict()


def same(a: dict[str, list], b: dict[str, list]) -> bool:
    """Column-wise equality, exact, with NaN equal to NaN (a point that does not move)."""
    def eq(x: object, y: object) -> bool:
        return x == y or (x != x and y != y)  # noqa: PLR0124 - NaN test

    return list(a) == list(b) and all(
        len(a[c]) == len(b[c]) and all(eq(x, y) for x, y in zip(a[c], b[c])) for c in a)


def rows(data: dict[str, list]) -> list[dict[str, object]]:
    return [dict(zip(data, r)) for r in zip(*data.values())]


# -- closed forms ----------------------------------------------------------------------------


def test_hexagon_backward_forward_closed_forms(tmp_path: Path) -> None:
    """F+ < F- < 2F+: backward -L max(0, A - (4F- - 2F+)/k),
    forward L max(0, A - (5F+ - F-)/2k)."""
    data = run_spec(tmp_path, """
crawler: {stiffness: 1.6, rest_length: 0.8, friction_forward: 0.9, friction_backward: 1.2}
gait: {name: backward, amplitude: 6.0, phase_duration: 0.7}
periods: 30
vary:
  gait: [backward, forward]
  friction_backward: [1.2, 1.6]
  amplitude: [0.6, 1.4, 2.2, 2.5, 3.1, 4.0, 6.5, 9.0]
""", "--workers", "1")
    k, length, fp = 1.6, 0.8, 0.9
    below = 0
    for r in rows(data):
        fm, amp = r["friction_backward"], r["amplitude"]
        if r["gait"] == "backward":
            if amp < (fp + fm) / k:
                continue  # below the strategy's own range (docs/model.md gives no formula there)
            want = -length * max(0.0, amp - (4 * fm - 2 * fp) / k)
        else:
            want = length * max(0.0, amp - (5 * fp - fm) / (2 * k))
        below += want == 0.0
        if want == 0.0:  # no motion: zero to round-off, the orbit's own (no 1e-9 threshold)
            assert abs(r["displacement_per_period"]) <= 1e-14 * 2 * length, r
        else:
            assert r["displacement_per_period"] == pytest.approx(want, abs=1e-12), r
        assert r["stroke_per_period"] == pytest.approx(4 * amp, rel=1e-15)
        assert r["periodic"] and r["unique"] and r["periods_to_periodic"] < r["periods_run"]
        assert r["orbit_exact"] == (r["contraction"] < 1.0), r
    assert below >= 5  # the grid holds points below threshold: zero motion


def test_sawtooth_both_regimes_and_one_segment(tmp_path: Path) -> None:
    """Sawtooth: N = 2 forward L1 max(0, d - 3F+/k1) if F- > 2F+, zero if F- < 2F+;
    N = 1: L max(0, d - 2F+/k) in both regimes."""
    data = run_spec(tmp_path, """
crawler: {stiffness: 1.3, rest_length: 0.7, friction_forward: 0.8, friction_backward: 1.2}
gait: {name: sawtooth, amplitude: 1.0}
periods: 30
vary:
  segments: [1, 2]
  friction_backward: [1.2, 2.4]
  amplitude: [0.5, 1.5, 2.0, 4.0, 7.5]
""", "--workers", "1")
    k, length, fp = 1.3, 0.7, 0.8
    zero = 0
    for r in rows(data):
        n, fm, d = r["segments"], r["friction_backward"], r["amplitude"]
        if n == 1:
            want = length * max(0.0, d - 2 * fp / k)
        elif fm > 2 * fp:
            want = length * max(0.0, d - 3 * fp / k)
        else:
            want = 0.0
        zero += want == 0.0
        assert r["displacement_per_period"] == pytest.approx(want, abs=1e-12), r
        if fm >= n * fp:  # no leg can slide backward: each slides d forward against F+
            assert r["dissipated_per_period"] == pytest.approx((n + 1) * fp * want,
                                                               rel=1e-12, abs=1e-12), r
    assert zero >= 5


def test_closed_loop_backward_against_its_calibration(tmp_path: Path) -> None:
    """The calibrated backward gait (N = 2, uniform k, L, F-) slides every leg by
    delta = L (A - 3F-/(2k)) per period: stroke 4A, minus the steering 6F-/k, over 4/L."""
    data = run_spec(tmp_path, BASE + """periods: 10
vary:
  closed_loop: [false, true]
  amplitude: [2.0, 3.5, 6.0]
""", "--workers", "1")
    k, length, fp, fm = 1.0, 1.0, 1.0, 1.5
    for r in rows(data):
        amp = r["amplitude"]
        if r["closed_loop"]:
            want = -length * max(0.0, amp - 1.5 * fm / k)
        elif amp < (fp + fm) / k:
            continue
        else:
            want = -length * max(0.0, amp - (4 * fm - 2 * fp) / k)
        assert r["displacement_per_period"] == pytest.approx(want, abs=1e-12), r


def test_random_points_inside_ranges_and_independent_of_chunking(tmp_path: Path) -> None:
    spec = BASE + """periods: 5
random: {count: 40, seed: 7}
vary:
  friction_backward: {from: 1.1, to: 1.9}
  amplitude: {from: 0.5, to: 20, log: true}
  gait: [backward, forward]
"""
    a = run_spec(tmp_path, spec + "chunk_points: 3\n", "--workers", "1", name="a")
    b = run_spec(tmp_path, spec + "chunk_points: 40\n", "--workers", "1", name="b")
    assert same(a, b)
    assert all(1.1 <= v <= 1.9 for v in a["friction_backward"])
    assert all(0.5 <= v <= 20 for v in a["amplitude"])
    assert set(a["gait"]) == {"backward", "forward"}
    assert len(set(a["amplitude"])) == 40


def test_results_hold_the_periodic_columns_as_documented(tmp_path: Path) -> None:
    """results.parquet's columns after the varied ones are compute.RESULT_COLUMNS (the
    periodic run's COLUMNS and the cost of transport), typed and nullable as they say, and
    docs/atlas.md's table lists them in that order with those meanings."""
    from crawler_ros.sweep.compute import RESULT_COLUMNS

    spec = tmp_path / "s.yaml"
    spec.write_text(BASE + "periods: 2\nvary: {amplitude: [0.5, 6.0]}\n")
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--no-atlas",
                     "--workers", "1"]) == 0
    schema = pq.read_schema(tmp_path / "o" / "results.parquet")
    assert schema.names == ["point", "amplitude", *RESULT_COLUMNS]
    types = {"float": pa.float64(), "int": pa.int64(), "bool": pa.bool_()}
    for name, c in RESULT_COLUMNS.items():
        field = schema.field(name)
        assert (field.type, field.nullable) == (types[c.kind], c.null is not None), name
    docs = (Path(__file__).resolve().parents[1] / "docs" / "atlas.md").read_text()
    table = [re.split(r"(?<!\\)\|", line)[1:3] for line in docs.splitlines()
             if line.startswith("| `") and "`point`" not in line]
    listed = [(name.strip().strip("`"), meaning.strip()) for name, meaning in table]
    want = [(n, c.meaning.replace("|", "\\|")) for n, c in RESULT_COLUMNS.items()]
    assert [x for x in listed if x[0] in RESULT_COLUMNS] == want




@pytest.mark.parametrize("vary", [
    "random: {count: 300, seed: 11}\nvary:\n  segments: {from: 1, to: 3}\n"
    "  gait: [sawtooth, lean]\n  friction_forward: [0.8, 1.1]\n"
    "  friction_backward: {from: 1.1, to: 3.5}\n  amplitude: {from: 0.5, to: 9.0}\n"
    "  phase_duration: [0.5, 1.3]\n",
    "vary:\n  gait: [backward, forward, both_ways, lean]\n"
    "  stiffness: [1.3, [0.8, 1.6]]\n  friction_forward: [[0.7, 1.0, 1.2], 0.9]\n"
    "  rest_length: [[1.2, 0.7]]\n  amplitude: {from: 0.5, to: 9.0, count: 7}\n",
    # a group whose every column is the same for all its points (one row each, in the batch)
    "random: {count: 5, seed: 3}\nvary:\n  gait: [forward]\n",
])
def test_batched_chunks_equal_the_model_point_by_point(vary: str, tmp_path: Path) -> None:
    """Chunks mixing N, gaits and per-segment/per-leg lists: every row equals
    ``run_periodic`` of the point's CrawlerParams and gait_steps, built here by hand."""
    from crawler_ros.model import CrawlerParams, run_periodic
    from crawler_ros.model.periodic import COLUMNS
    from crawler_ros.model.strategies import gait_steps

    data = run_spec(tmp_path, BASE + "periods: 40\nchunk_points: 50\n" + vary, "--workers",
                    "1")
    assert len(data["point"]) in (300, 112, 5)
    for r in rows(data):
        n = r.get("segments", 2)
        each = {"stiffness": 1.0, "rest_length": 1.0, "friction_forward": 1.0,
                "friction_backward": 1.5, "gait": "backward", **r}
        lists = {}
        for key, size in (("stiffness", n), ("rest_length", n), ("friction_forward", n + 1),
                          ("friction_backward", n + 1)):
            v = each[key]
            lists[key] = [v[0]] * size if isinstance(v, list) and len(v) == 1 else (
                v if isinstance(v, list) else [v] * size)
        want = run_periodic(CrawlerParams(**lists), gait_steps(
            each["gait"], r.get("amplitude", 6.0), r.get("phase_duration", 1.0), n), 40)
        for name in COLUMNS:
            assert r[name] == getattr(want, name), (name, r)


# -- local vs Dask ---------------------------------------------------------------------------

SPEC_CLUSTER = BASE + """periods: 20
chunk_points: 16
vary:
  gait: [backward, forward, both_ways]
  friction_backward: {from: 1.05, to: 1.95, count: 8}
  amplitude: {from: 0.5, to: 9.0, count: 6}
"""


def test_local_pool_and_dask_cluster_identical(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    local = run_spec(tmp_path, SPEC_CLUSTER, "--workers", "2", name="local")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        remote = run_spec(tmp_path, SPEC_CLUSTER, "--scheduler", cluster.scheduler_address,
                          name="dask")
    assert len(local["point"]) == 144
    assert same(local, remote)
    assert ((tmp_path / "local" / "results.parquet").read_bytes()
            == (tmp_path / "dask" / "results.parquet").read_bytes())


# -- resume ----------------------------------------------------------------------------------

SPEC_RESUME = BASE + """periods: 40
chunk_points: 1
vary:
  gait: [backward, forward]
  friction_backward: {from: 1.05, to: 1.95, count: 10}
  amplitude: {from: 0.5, to: 9.0, count: 12}
"""


def test_killed_sweep_resumes_every_point_once(tmp_path: Path) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC_RESUME)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "crawler_ros.cli.main", "sweep", str(spec), "--out", str(out),
           "--no-atlas", "--workers", "1", "--checkpoint", "0"]  # each chunk stored when done
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if any((out / "chunks").glob("part-*.parquet")):
                break
            time.sleep(0.005)
        assert proc.poll() is None, "the sweep finished before it could be interrupted"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait(timeout=30)
    parts = list((out / "chunks").glob("part-*.parquet"))
    assert 1 <= len(parts) < 240 and not (out / "results.parquet").exists()
    resumed = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming" in resumed.stderr
    data = pq.read_table(out / "results.parquet").to_pydict()
    assert data["point"] == list(range(240))  # every point, once, in order
    fresh = run_spec(tmp_path, SPEC_RESUME, "--workers", "1", name="fresh")
    assert same(data, fresh)
    # the same SPEC again: complete, nothing recomputed; another SPEC in this DIR: refused
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and "complete" in again.stderr
    other = tmp_path / "other.yaml"
    other.write_text(SPEC_RESUME.replace("periods: 40", "periods: 41"))
    refused = subprocess.run([*cmd[:4], str(other), *cmd[5:]], capture_output=True, text=True,
                             timeout=60)
    assert refused.returncode == 2 and "different SPEC" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1


# -- bad SPECs -------------------------------------------------------------------------------

BAD = {
    "unknown parameter": (BASE + "periods: 3\nvary: {frction: [1, 2]}\n", "unknown parameter"),
    "empty range": (BASE + "periods: 3\nvary: {amplitude: {from: 5, to: 1, count: 3}}\n",
                    "empty range"),
    "empty list": (BASE + "periods: 3\nvary: {amplitude: []}\n", "empty list"),
    "count 0": (BASE + "periods: 3\nvary: {amplitude: {from: 1, to: 5, count: 0}}\n",
                "count: must be between 1"),
    "negative friction": (BASE + "periods: 3\nvary: {friction_forward: [1.0, -0.5]}\n",
                          "must be > 0"),
    "negative base friction": (BASE.replace("friction_forward: 1.0", "friction_forward: -1")
                               + "periods: 3\nvary: {amplitude: [1]}\n", "must be > 0"),
    "gait not for N": (BASE + "periods: 3\nvary: {segments: [2, 3]}\n",
                       "defined for 2 segments, not 3"),
    "unknown gait": (BASE + "periods: 3\nvary: {gait: [backward, moonwalk]}\n", "unknown gait"),
    "too many points": (BASE + "periods: 3\nvary:\n"
                        "  amplitude: {from: 1, to: 5, count: 100000}\n"
                        "  stiffness: {from: 1, to: 5, count: 100000}\n", "50000000 points"),
    "too many chunks": (BASE + "periods: 3\nchunk_points: 1\nvary:\n"
                        "  amplitude: {from: 1, to: 5, count: 100001}\n",
                        "chunk_points: 1 makes 100001 chunks"),
    "alias bomb": ("a: &a [1, 1]\nb: &b [*a, *a]\n" + BASE
                   + "periods: 3\nvary: {amplitude: [1]}\n", "aliases"),
    "no vary": (BASE + "periods: 3\n", "missing 'vary'"),
    "periods 0": (BASE + "periods: 0\nvary: {amplitude: [1]}\n", "periods: must be between"),
    "closed loop gait": (BASE + "periods: 3\nvary: {gait: [sawtooth], closed_loop: [true]}\n",
                         "closed loop knows"),
    "stiffness out of range": (BASE + "periods: 3\nvary: {stiffness: [1.0, 1.0e+200]}\n",
                               "some points would have stiffness[0]: k/L"),
    "k/L out of range": (BASE + "periods: 3\nvary:\n  stiffness: {from: 1.0e-100, to: 1.0, "
                         "count: 3}\n  rest_length: [1.0, [1.0e+60, 1.0]]\n",
                         "some points would have stiffness[0]: k/L = 1e-100/1e+60"),
    "rates out of range": (BASE + "periods: 3\nvary:\n  amplitude: [1.0e+145]\n"
                           "  phase_duration: [1.0e-10, 1.0]\n",
                           "some points would have period.eps_rate"),
    "duration out of range": (BASE + "periods: 3\nvary: {phase_duration: [1.0e+150]}\n",
                              "some points would have period: lasts"),
    "not yaml": ("crawler: [\n", "not valid YAML"),
    "deep nesting": ("[" * 100 + "]" * 100, "nested deeper"),
    "deep block nesting": ("".join(f"{' ' * i}k:\n" for i in range(60)) + " " * 60 + "1\n",
                           "nested deeper"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_spec_refused_with_one_line(case: str, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    text, reason = BAD[case]
    spec = tmp_path / "bad.yaml"
    spec.write_text(text)
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and reason in err, err
    assert not (tmp_path / "out").exists()  # refused before anything is written


def test_bad_spec_subprocess_exit_2_no_traceback(tmp_path: Path) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text(BAD["gait not for N"][0])
    r = subprocess.run([sys.executable, "-m", "crawler_ros.cli.main", "sweep", str(spec),
                        "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


# -- atlas -----------------------------------------------------------------------------------


@pytest.mark.parametrize("vary", [
    "  stiffness: [1.0, [1.0, 2.0]]\n  amplitude: {from: 1, to: 8, count: 4}\n"
    "  friction_backward: [1.2, 1.8]\n",
    "  closed_loop: [false, true]\n  amplitude: {from: 1, to: 8, count: 4}\n",
    "  gait: [sawtooth, lean]\n  segments: {from: 1, to: 3}\n",
])
def test_atlas_drawn_for_maps_lines_and_lists(vary: str, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    spec = tmp_path / "s.yaml"
    spec.write_text(BASE + "periods: 5\nvary:\n" + vary)
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    png = (tmp_path / "o" / "atlas.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) < 200_000


def _png_size(path: Path) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk (read here, not by the code that wrote it)."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_atlas_dpi_scales_the_raster_and_is_bounded(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """--dpi 144 draws the maps at twice the pixels of the default 72; out-of-range refused."""
    pytest.importorskip("matplotlib")
    spec = tmp_path / "s.yaml"
    spec.write_text(BASE + "periods: 5\nvary:\n  amplitude: {from: 1, to: 8, count: 4}\n")
    args = ["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "1"]
    assert cli_main([*args, "--atlas", str(tmp_path / "screen.png")]) == 0
    assert cli_main([*args, "--atlas", str(tmp_path / "print.png"), "--dpi", "144"]) == 0
    (w1, h1), (w2, h2) = _png_size(tmp_path / "screen.png"), _png_size(tmp_path / "print.png")
    assert abs(w2 - 2 * w1) <= 2 and abs(h2 - 2 * h1) <= 2
    capsys.readouterr()
    with pytest.raises(SystemExit) as e:
        cli_main([*args, "--atlas", str(tmp_path / "x.png"), "--dpi", "5000"])
    assert e.value.code == 2 and "must be in 10..1200" in capsys.readouterr().err


@settings(max_examples=300, deadline=None)
@given(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6), st.integers(1, 3000))
def test_a_range_axis_column_is_at_bit_for_bit(low: float, high: float, count: int) -> None:
    """The grid values numpy computes for a chunk are ``Axis.at``'s, to the bit (sign of
    zero included), the end points exact."""
    import math

    import numpy as np

    from crawler_ros.sweep.spec import Axis

    axis = Axis("amplitude", None, low, high, count)
    column = axis.column(np.arange(count))
    assert column is not None
    for k, x in enumerate(column.tolist()):
        y = axis.at(k)
        assert x == y and math.copysign(1.0, x) == math.copysign(1.0, y), (k, x, y)
    assert Axis("amplitude", None, 1.0, 10.0, 5, log=True).column(np.arange(5)) is None
