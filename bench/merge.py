"""Benchmark: the memory and time of a sweep's merge, on synthetic chunks of a large sweep.

The solver is not run: the chunks of a SPEC of ``--points`` points (the paper atlas's
shape: 4 gaits x F- x amplitude, so a text column and two float columns are varied) are
written through ``SweepDir.write_chunk`` with the SPEC's own varied values and made-up
result values of the right types, one for every result column of the schema (whatever
they are). Then a fresh process opens the directory and merges it; its peak resident
memory (``ru_maxrss``) is printed beside the same process's peak after merely opening the
directory and reading one chunk (the baseline: interpreter, pyarrow, one chunk), and the
size of the results as an Arrow table in memory (what a merge holding every chunk at once
would need at the least).

Run: ``python -m bench.merge --points 50000000`` from the repository root (about 10 min and
2 GB of disk here); ``--smoke`` (or ``--quick``) for 300k points, a few seconds, checked by
the tests.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from crawler_ros.sweep import SweepDir, sweep_from_dict
from crawler_ros.sweep.spec import parse_yaml
from crawler_ros.sweep.store import schema

from .measure import NoMeasurement, measured

ROOT = Path(__file__).resolve().parents[1]

SPEC = """crawler: {stiffness: 1.0, rest_length: 1.0, friction_forward: 1.0,
          friction_backward: 1.5}
gait: {name: backward, amplitude: 6.0, phase_duration: 1.0}
periods: 60
vary:
  gait: [backward, forward, both_ways, sawtooth]
  friction_backward: {from: 1.02, to: 3.0, count: %d}
  amplitude: {from: 0.25, to: 10, count: %d, log: true}
"""


def spec_text(points: int) -> str:
    """A SPEC of 4 x a x b points, a x b as square as it goes, 4ab <= points."""
    side = max(1, math.isqrt(points // 4))
    return SPEC % (side, max(1, points // 4 // side))


def synthetic(sweep, chunk: int, rng: np.random.Generator) -> dict:  # noqa: ANN001
    """The chunk's point and varied columns, and made-up values for every other column."""
    import pyarrow as pa

    indices = sweep.chunk_range(chunk)
    n = len(indices)
    columns: dict = {"point": np.arange(indices.start, indices.stop, dtype=np.int64),
                     **sweep.value_columns(indices)}
    for f in schema(sweep):
        if f.name in columns:
            continue
        if pa.types.is_floating(f.type):
            values = np.round(rng.normal(size=n), 3)  # a few digits: compresses like results
        elif pa.types.is_integer(f.type):
            values = rng.integers(1, 60, size=n)
        elif pa.types.is_boolean(f.type):
            values = rng.random(n) < 0.9
        else:
            raise NoMeasurement("the merge", f"no synthetic values for {f.name}: {f.type}")
        columns[f.name] = np.ma.masked_array(values, mask=rng.random(n) < 0.05) \
            if f.nullable else values
    return columns


def write(out: Path, points: int) -> tuple[int, float]:
    """The synthetic chunks of a ``points``-point sweep in ``out``; (points, seconds)."""
    text = spec_text(points)
    sweep = sweep_from_dict(parse_yaml(text))
    start = time.perf_counter()
    d = SweepDir(out, sweep, text)
    rng = np.random.default_rng(1)
    try:
        for k in range(sweep.chunks):
            d.write_chunk(k, synthetic(sweep, k, rng))
    finally:
        d.close()
    return sweep.total, time.perf_counter() - start


def measure(out: Path, what: str) -> dict:
    """In this process: open ``out`` and merge it (``merge``) or read one chunk (``open``)."""
    import pyarrow.parquet as pq

    text = (out / "spec.yaml").read_text()
    sweep = sweep_from_dict(parse_yaml(text))
    start = time.perf_counter()
    d = SweepDir(out, sweep, text)
    try:
        if what == "merge":
            d.merge()
        else:
            d.read_chunk(0)
    finally:
        d.close()
    seconds = time.perf_counter() - start
    result: dict = {"peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                    "seconds": seconds}
    if what == "merge":
        f = pq.ParquetFile(out / "results.parquet")
        result.update(rows=f.metadata.num_rows, row_groups=f.num_row_groups,
                      file_mb=(out / "results.parquet").stat().st_size / 2**20,
                      arrow_mb=f.read_row_group(0).nbytes / f.metadata.row_group(0).num_rows
                      * f.metadata.num_rows / 2**20)
    return result


def child(out: Path, what: str) -> dict:
    r = subprocess.run([sys.executable, "-m", "bench.merge", "--child", what, str(out)],
                       capture_output=True, text=True, check=False, cwd=ROOT)
    if r.returncode != 0:
        raise NoMeasurement(f"the {what}", f"its process failed: {r.stderr.strip()[-300:]}")
    return json.loads(r.stdout)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=50_000_000)
    ap.add_argument("--smoke", "--quick", action="store_true", help="300k points: seconds")
    ap.add_argument("--dir", type=Path, default=None, help="where to write (default: a temp "
                                                           "directory, removed after)")
    ap.add_argument("--child", nargs=2, metavar=("WHAT", "DIR"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(measure(Path(args.child[1]), args.child[0])))
        return 0
    points = 300_000 if args.smoke else args.points
    base = Path(tempfile.mkdtemp(prefix="crawler-merge-", dir=args.dir))
    try:
        out = base / "sweep"
        total, seconds = write(out, points)
        print(f"wrote {total:,} points of synthetic chunks in {seconds:.1f} s")
        baseline = child(out, "open")
        merged = child(out, "merge")
        if merged["rows"] != total:
            raise NoMeasurement("the merge", f"merged {merged['rows']} rows of {total}")
        for figures, what in ((baseline, "opening"), (merged, "the merge")):
            measured(figures["peak_mb"], f"the peak memory of {what}")
        print(f"peak RSS opening the directory and reading one chunk: "
              f"{baseline['peak_mb']:.0f} MB")
        print(f"peak RSS of the merge: {merged['peak_mb']:.0f} MB ({merged['seconds']:.1f} s; "
              f"{merged['row_groups']} row groups; results {merged['file_mb']:.0f} MB on disk, "
              f"{merged['arrow_mb']:.0f} MB as an Arrow table)")
        print(f"merge above baseline: {merged['peak_mb'] - baseline['peak_mb']:.0f} MB for "
              f"{total:,} points")
    finally:
        shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
