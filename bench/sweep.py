"""Benchmark: the sweep against its baselines, measured in the same run, printed as ratios.

1. Solver throughput: intervals per second per core of a sweep (every point, chunk files
   and merge included) against one long single-crawler run (many periods) of the compiled
   solver, events not recorded, at a representative point of the same sweep (goal >= 0.5).
   The rule: the cost of an interval grows with the slip events in it (each face of K met
   is one more projection and contact search), so the baseline runs the sweep's median
   point by events per interval: the sweep's points, from its own results.parquet after it
   ran, sorted by (events_per_period / phases per period, point index), the lower middle
   one. The old baseline, the grid's middle point (in the atlas: no events after settling,
   the cheapest kind of interval), is measured and printed too. Four sweeps: the paper's
   atlas (points settle in 1-3 periods: the per-point set-up weighs; 10k points, where the
   fixed cost of its chunk files and the merge's fsyncs weighs too, and 100k), the slow
   settler of docs/model.md (forward below threshold; 20k points) and an N = 8 lean gait
   (4k points); best of 3, the sweep and its baseline interleaved.
2. Points per second of the sweep (local default: one process per core) against a plain
   Python loop of ``Crawler(params).run(gait_schedule(..., periods))`` over the same points
   (goal >= 20x); the loop runs the SPEC's ``periods`` as a user without the periodicity
   test would.
3. Scaling on a local Dask cluster (127.0.0.1): 1 worker against 2 (efficiency
   t1 / (2 t2), goal >= 0.8), on the N = 8 lean sweep (solver-bound) and on the 1M-point
   atlas (~3 us a point: the parent's chunk files and merge take a core's share).
4. A one-million-point sweep, measured (``--quick``: extrapolated from 200k points, and said).
5. The exact limit cycles against the iteration they replace (the same sweep with every batch
   run ``exact=False``), in one process: points/s and periods per point on the two settling
   bands of the paper atlas and on the atlas itself.

Run from the repository root: ``python -m bench.sweep`` (a minute or two on 2 cores);
``--quick`` for a shorter run, ``--smoke`` for every part in seconds (tiny sweeps, one round:
the tests run it), ``--parts 3`` for one part. The load average is printed before each part:
the machine is shared, and a busy core halves parts 2-4. A figure that cannot be measured
stops the run (exit 1, one line), never printed as 0.
"""

from __future__ import annotations

import argparse
import functools
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Any

from crawler_ros.model import Crawler, CrawlerParams, gait_schedule
from crawler_ros.model.strategies import gait_phases
from crawler_ros.sweep import SweepDir, default_workers, run_sweep, sweep_from_dict
from crawler_ros.sweep.spec import parse_yaml

from .measure import measured

#: How big the run is: "full", "quick" or "smoke" (``--quick``, ``--smoke``).
SIZE = ["full"]


def size(full: int, quick: int, smoke: int) -> int:
    """The count for this run's size."""
    return {"full": full, "quick": quick, "smoke": smoke}[SIZE[0]]

BASE = """crawler: {stiffness: 1.0, rest_length: 1.0, friction_forward: 1.0,
          friction_backward: 1.5}
gait: {name: backward, amplitude: 6.0, phase_duration: 1.0}
"""
ATLAS = BASE + """periods: 60
vary:
  gait: [backward, forward, both_ways, sawtooth]
  friction_backward: {from: 1.02, to: 3.0, count: %d}
  amplitude: {from: 0.25, to: 10, count: 50}
"""
#: The slow settler of docs/model.md: the forward gait below threshold, periodic after ~35 periods
SETTLING = """crawler: {stiffness: 1.234, rest_length: 1.255, friction_forward: 1.0,
          friction_backward: 1.173}
gait: {name: forward, amplitude: 1.236, phase_duration: 1.0}
periods: 200
vary:
  friction_backward: {from: 1.1, to: 1.3, count: %d}
  amplitude: {from: 1.2, to: 1.5, count: 20}
"""
#: N = 8 lean: 9 phases per period, ~30 periods to settle
LEAN8 = """crawler: {stiffness: [1, 1, 1, 1, 1, 1, 1, 1], rest_length: [1, 1, 1, 1, 1, 1, 1, 1],
          friction_forward: 1.0, friction_backward: 2.0}
gait: {name: lean, amplitude: 5.0, phase_duration: 1.0}
periods: 200
vary:
  friction_backward: {from: 1.5, to: 3.0, count: %d}
  amplitude: {from: 4.0, to: 8.0, count: 20}
"""


def sweep_of(text: str):  # noqa: ANN201 - a Sweep and its text
    return sweep_from_dict(parse_yaml(text)), text


def timed_sweep(text: str, workers: int | None = None, scheduler: str | None = None
                ) -> tuple[float, dict[str, list]]:
    """(seconds, results) of a whole sweep into a fresh directory."""
    import pyarrow.parquet as pq

    sweep, spec = sweep_of(text)
    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    try:
        out = SweepDir(tmp / "out", sweep, spec)
        t0 = time.perf_counter()
        run_sweep(out, workers, scheduler)
        out.merge()
        seconds = time.perf_counter() - t0
        out.close()
        return seconds, pq.read_table(out.results).to_pydict()
    finally:
        shutil.rmtree(tmp)


def phases_per_point(sweep: object, data: dict[str, list]) -> list[int]:
    """Intervals (phases) per period of each result row's gait."""
    n = sweep.point(0, sweep.values(range(1))[0]).params.segments  # type: ignore[attr-defined]
    gaits = data.get("gait", [sweep.gait["name"]] * len(data["point"]))  # type: ignore[attr-defined]
    phases = {g: len(gait_phases(g, n)) for g in set(gaits)}
    return [phases[g] for g in gaits]


def intervals(sweep: object, data: dict[str, list]) -> int:
    """Intervals the solver played: periods run times phases per period, over all points."""
    return sum(p * k for p, k in zip(data["periods_run"], phases_per_point(sweep, data)))


def events_per_interval(sweep: object, data: dict[str, list]) -> dict[int, float]:
    """Point index -> slip events per interval of its last period (once periodic: the orbit's,
    which is what a long run of that point plays)."""
    return {i: e / k for i, e, k in zip(data["point"], data["events_per_period"],
                                        phases_per_point(sweep, data))}


def median_events_point(per_interval: dict[int, float]) -> int:
    """The baseline rule: the point of median events per interval (lower middle of the
    points sorted by (events per interval, point index), so a tie is decided by index)."""
    order = sorted(per_interval, key=lambda i: (per_interval[i], i))
    return order[(len(order) - 1) // 2]


def single_crawler_rate(sweep: object, index: int) -> tuple[float, float]:
    """(intervals/s, events per interval) of one long compiled run (300k intervals, 30k in
    a smoke run; events counted, not recorded) of the sweep's point ``index``; best of 3."""
    point = sweep.point(index, sweep.values(range(index, index + 1))[0])  # type: ignore[attr-defined]
    steps = list(point.steps) * (size(300_000, 300_000, 30_000) // len(point.steps))
    best = float("inf")
    for _ in range(3):
        c = Crawler(point.params, record_events=False)
        t0 = time.perf_counter()
        c.run(steps)
        best = min(best, time.perf_counter() - t0)
    return measured(len(steps) / best, "a long run's intervals/s"), c.event_count / len(steps)


def plain_loop_rate(data: dict[str, list], periods: int, sample: int) -> float:
    """Points/s of ``Crawler(...).run(gait_schedule(...))`` over every k-th point."""
    idx = list(range(0, len(data["point"]), max(1, len(data["point"]) // sample)))
    t0 = time.perf_counter()
    for i in idx:
        params = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, data["friction_backward"][i])
        Crawler(params).run(gait_schedule(data["gait"][i], data["amplitude"][i], 1.0, periods))
    return measured(len(idx) / (time.perf_counter() - t0), "the plain loop's points/s")


def dask_scaling(text: str) -> tuple[float, float]:
    """Seconds of the same sweep on a local Dask cluster of 1 and of 2 worker processes."""
    from distributed import LocalCluster

    times = []
    for n in (1, 2):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None) as cluster:
            times.append(min(timed_sweep(text, scheduler=cluster.scheduler_address)[0]
                             for _ in range(size(2, 2, 1))))  # best of 2: a shared machine
    return times[0], times[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sweeps")
    parser.add_argument("--smoke", action="store_true", help="tiny sweeps, one round")
    parser.add_argument("--parts", default="12345", help="which parts to run, e.g. 3 or 14")
    args = parser.parse_args()
    SIZE[0] = "smoke" if args.smoke else "quick" if args.quick else "full"
    cores = default_workers()
    print(f"cores: {cores}, load average: {os.getloadavg()[0]:.2f}")
    timed_sweep(BASE + "periods: 3\nvary: {amplitude: [1.0, 2.0]}\n", workers=1)  # imports
    for part in sorted(set(args.parts) & set(PARTS)):
        print(f"\n[load average {os.getloadavg()[0]:.2f}]")
        PARTS[part](cores)
    return 0


def part_solver(cores: int) -> None:
    """Part 1."""
    print("1. solver throughput per core: sweep (1 process, files included) vs one long run")
    print(f"   ({size(300, 300, 30)}k intervals, compiled, events not recorded) of the sweep's "
          "median point by")
    print("   events per interval (goal >= 0.5); in [ ]: vs the old baseline, the grid's middle")
    print("   point (events/interval: in the sweep's last period, in the long run)")
    for name, text in (("atlas", ATLAS % size(50, 20, 2)),
                       ("atlas", ATLAS % size(500, 100, 4)),
                       ("settling", SETTLING % size(1000, 100, 5)),
                       ("lean N=8", LEAN8 % size(200, 25, 2))):
        sweep = sweep_of(text)[0]
        t1, data = timed_sweep(text, workers=1)
        played = intervals(sweep, data)
        per_interval = events_per_interval(sweep, data)
        med, mid = median_events_point(per_interval), sweep.total // 2
        best, best_mid = (0.0, 0.0), (0.0, 0.0)
        for _ in range(size(3, 3, 1)):  # interleaved, best of each: load hits both alike
            t1 = min(t1, timed_sweep(text, workers=1)[0])
            best = max(best, single_crawler_rate(sweep, med))
            best_mid = max(best_mid, single_crawler_rate(sweep, mid))
        (single, ev), (single_mid, ev_mid) = best, best_mid
        rate = measured(played / t1, f"the {name} sweep's intervals/s")
        print(f"   {name:9s} {len(data['point']):6d} points, {played / len(data['point']):6.1f} "
              f"intervals/point: {rate / 1e6:.2f} M intervals/s "
              f"({t1 / len(data['point']) * 1e6:.1f} us/point)")
        print(f"     vs median point #{med} ({per_interval[med]:.2f} events/interval in the "
              f"sweep, {ev:.2f} in the long run) {single / 1e6:.2f} M = {rate / single:.2f}x")
        print(f"     [old: middle point #{mid} ({per_interval[mid]:.2f}, {ev_mid:.2f}) "
              f"{single_mid / 1e6:.2f} M = {rate / single_mid:.2f}x]")


def part_points(cores: int) -> None:
    """Part 2."""
    print("2. points/s, sweep (all cores) vs plain Crawler(...).run loop (goal >= 20x)")
    text = ATLAS % size(500, 100, 4)  # 100k / 20k points: pool start-up amortised
    t_all, data = timed_sweep(text)
    sweep_rate = measured(len(data["point"]) / t_all, "the sweep's points/s")
    loop_rate = plain_loop_rate(data, 60, size(300, 100, 20))
    print(f"   sweep {sweep_rate:,.0f} points/s on {cores} cores; loop {loop_rate:,.0f} "
          f"points/s (60 periods, events recorded): {sweep_rate / loop_rate:.0f}x")


def part_dask(cores: int) -> None:
    """Part 3: sweeps that keep one worker busy for seconds. Two kinds: the N = 8 lean gait,
    where the solver's work dominates, and the 1M-point atlas, where a point costs ~3 us
    and the parent's share (chunk files, merge) competes with the workers for the cores."""
    print("3. local Dask cluster, 1 vs 2 workers (goal >= 0.8)")
    kinds = (("lean N=8", LEAN8 % size(1000, 250, 5)),  # 20k / 5k points
             ("atlas", ATLAS % size(5000, 1000, 10)))  # 1M / 200k points
    for name, text in kinds[:1] if SIZE[0] == "smoke" else kinds:
        t1, t2 = (measured(s, f"the {name} sweep on Dask") for s in dask_scaling(text))
        print(f"   {name:9s} {sweep_of(text)[0].total:8d} points: 1 worker {t1:.2f} s, "
              f"2 workers {t2:.2f} s: efficiency {t1 / (2 * t2):.2f}")


def part_million(cores: int) -> None:
    """Part 4."""
    print("4. one million points (atlas spec, local, all cores)")
    count = size(5000, 1000, 10)  # 1M, 200k or 2k points
    t, data = timed_sweep(ATLAS % count)
    n = len(data["point"])
    measured(n / t, "a large sweep's points/s")
    verb = "measured" if n == 1_000_000 else f"extrapolated from {n:,} points measured"
    print(f"   {n:,} points in {t:.1f} s ({n / t:,.0f} points/s); 1M points: "
          f"{t * 1e6 / n:.1f} s ({verb})")


#: The settling band of both ways at small amplitude (docs/atlas.md, "How many periods")
BOTH_WAYS_SMALL = BASE + """periods: 200
vary:
  gait: [both_ways]
  friction_backward: {from: 1.02, to: 1.98, count: %d}
  amplitude: {from: 0.25, to: 2.5, count: 40}
"""


@contextmanager
def iteration_only() -> Iterator[None]:
    """The sweep as it was before the exact orbits: every batch with ``exact=False`` (the
    iteration until the state repeats to 1e-12; in this process, so run with one worker)."""
    from crawler_ros.sweep import compute

    exact = compute.run_periodic_batch  # type: ignore[attr-defined]  # the module's own name
    setattr(compute, "run_periodic_batch", functools.partial(exact, exact=False))  # noqa: B010
    try:
        yield
    finally:
        setattr(compute, "run_periodic_batch", exact)  # noqa: B010


def part_orbits(cores: int) -> None:
    """Part 5: the exact limit cycles against the iteration they replace, the same sweeps in
    one process (files included), interleaved, best of 3."""
    print("5. exact orbits vs the iteration (the previous sweep), 1 process, best of 3:")
    print("   points/s, periods played per point, the largest |d| of points that do not move")
    for name, text in (("settling (forward below threshold)", SETTLING % size(1000, 100, 5)),
                       ("settling (both ways, small amplitude)",
                        BOTH_WAYS_SMALL % size(500, 50, 5)),
                       ("paper atlas", ATLAS % size(500, 100, 4))):
        runs: dict[str, tuple[float, dict[str, list[Any]]]] = {}
        for _ in range(size(3, 3, 1)):
            for mode in ("iteration", "exact"):
                with iteration_only() if mode == "iteration" else nullcontext():
                    t, data = timed_sweep(text, workers=1)
                if mode not in runs or t < runs[mode][0]:
                    runs[mode] = (t, data)
        (ti, di), (te, de) = runs["iteration"], runs["exact"]
        n = len(de["point"])
        pi, pe = (sum(d["periods_run"]) / n for d in (di, de))
        measured(n / ti, f"the iteration's points/s ({name})")
        measured(n / te, f"the exact orbits' points/s ({name})")
        print(f"   {name}: {n:,} points")
        print(f"     iteration {n / ti:>10,.0f} points/s, {pi:6.2f} periods/point")
        print(f"     exact     {n / te:>10,.0f} points/s, {pe:6.2f} periods/point: "
              f"{ti / te:.2f}x the points/s, {pi / pe:.1f}x fewer periods")
        exact = sum(de["orbit_exact"]) / n
        still = [abs(x) for x in de["displacement_per_period"] if x == x and abs(x) < 1e-9]
        old = [abs(x) for x in di["displacement_per_period"] if x == x and abs(x) < 1e-9]
        print(f"     orbits solved exactly: {exact:.1%}; points that do not move: largest |d| "
              f"{max(still, default=0.0):.1e} (iteration: {max(old, default=0.0):.1e})")


PARTS = {"1": part_solver, "2": part_points, "3": part_dask, "4": part_million,
         "5": part_orbits}


if __name__ == "__main__":
    sys.exit(main())
