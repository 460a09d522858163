"""Benchmark: the exact solver against a generic incremental time-stepper, in one run.

For each workload it measures eps-rate intervals per second of the exact solver (its compiled
kernel, and the pure-Python reference it mirrors), then runs
the independent incremental-minimisation stepper (test/reference.py: scipy L-BFGS-B on each
step) on a prefix of the same history with ever smaller steps until its leg positions agree
with the exact ones to 1e-6, and prints the time per interval of both and their ratio. The
prefixes are long enough to hold corners of K inside steps (where a time-stepper is first
order), as a whole history does.
Then the default paths users take, each against a baseline measured in the same run:
intervals/s with and without recorded events (and their ratio, goal <= 2x); a Schedule with
``repeat`` against the same steps as a flat list; ``crawler-ros simulate --json`` of 1M
events, seconds; a YAML schedule of 1e5 flat steps, seconds, against PyYAML's pure-Python
safe loader on a fifth of it; ``run_periodic`` per sweep point.

``--against DIR`` measures the kernel's paths (``kernel_paths``: the public API both trees
have) in this tree and in another source tree of the package with its extension built in
place (e.g. ``git worktree add /tmp/old COMMIT`` then ``python setup.py build_ext --inplace``
there), each in its own process, interleaved round by round so that the machine's load hits
both alike, and prints the medians and their ratio.

Everything is single-threaded; run it from the repository root with ``python -m
bench.solver`` (``--quick`` for a shorter run, ``--paths`` for the default paths only).
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core, for both sides
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from crawler_ros.model import Crawler, CrawlerParams, Step, gait_schedule  # noqa: E402
from crawler_ros.model.periodic import run_periodic, run_periodic_batch  # noqa: E402
from crawler_ros.model.strategies import gait_steps  # noqa: E402

from .testing import load  # noqa: E402

OracleCrawler = load("oracle").OracleCrawler
IncrementalStepper = load("reference").IncrementalStepper

ROOT = Path(__file__).resolve().parents[1]

ACCURACY = 1e-6
STEP_LADDER = (1.0, 0.5, 0.25, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001)
STEPPER_BUDGET_S = 20.0  # per workload: the ladder stops when this is spent


def random_steps(n: int, count: int, seed: int) -> list[Step]:
    rng = random.Random(seed)
    return [Step(rng.uniform(0.1, 1.0), tuple(rng.uniform(-3.0, 3.0) for _ in range(n)))
            for _ in range(count)]


def workloads(scale: int) -> list[tuple[str, CrawlerParams, list[Step], int]]:
    """(name, params, history, prefix length for the stepper)."""
    two = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    five = CrawlerParams([1.0, 1.3, 0.8, 1.1, 0.9], [1.0, 0.8, 1.2, 1.0, 0.9], 1.0, 2.5)
    return [
        ("N=2 backward", two, gait_steps("backward", 8.0, 1.0) * (6000 * scale), 18),
        ("N=2 random", two, random_steps(2, 10000 * scale, 1), 30),
        ("N=5 lean (backward)", five, gait_steps("lean", 12.0, 1.0, 5) * (1000 * scale), 12),
        # a prefix of 10 intervals happens to hold no corner where the stepper's step size
        # matters: there it is exact with one step per interval, and the ratio was ~900x
        ("N=5 random", five, random_steps(5, 4000 * scale, 2), 40),
    ]


def time_exact(params: CrawlerParams, steps: list[Step], compiled: bool,
               repeats: int = 3) -> float:
    """Best-of-``repeats`` seconds per interval (``compiled=False``: the test oracle)."""
    best = float("inf")
    for _ in range(repeats):
        crawler = (Crawler if compiled else OracleCrawler)(params, record_events=False)
        t0 = time.perf_counter()
        crawler.run(steps)
        best = min(best, time.perf_counter() - t0)
    return best / len(steps)


def time_stepper(params: CrawlerParams, steps: list[Step]) -> tuple[float, float, float, bool]:
    """(seconds per interval, step size, error, reached) at the coarsest step meeting 1e-6."""
    exact = Crawler(params, record_events=False)
    exact.run(steps)
    spent = 0.0
    result = (float("nan"), float("nan"), float("nan"), False)
    for dt in STEP_LADDER:
        ref = IncrementalStepper(params.stiffness, params.rest_length, params.friction_forward,
                                 params.friction_backward)
        t0 = time.perf_counter()
        ref.run([(s.duration, s.eps_rate) for s in steps], dt)
        elapsed = time.perf_counter() - t0
        spent += elapsed
        error = max(abs(a - b) for a, b in zip(ref.x, exact.legs))
        result = (elapsed / len(steps), dt, error, error <= ACCURACY)
        if error <= ACCURACY or spent > STEPPER_BUDGET_S:
            break
    return result


def best_of(fn, repeats: int = 3) -> float:  # type: ignore[no-untyped-def]
    """Best-of-``repeats`` seconds of ``fn()``."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def default_paths(quick: bool) -> None:
    """The default paths, each beside its baseline of the same run."""
    two = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    periods = 10_000 if quick else 100_000
    steps = gait_steps("backward", 8.0, 1.0) * periods
    schedule = gait_schedule("backward", 8.0, 1.0, periods)
    count = len(steps)

    def rate(fn) -> float:  # type: ignore[no-untyped-def]
        return count / best_of(fn, 7)  # short runs on a shared machine: best of 7

    def ours(what, events: bool):  # type: ignore[no-untyped-def]
        return lambda: Crawler(two, record_events=events).run(what)

    rows = [("Crawler.run(list), no events", rate(ours(steps, False))),
            ("Crawler.run(list), events recorded", rate(ours(steps, True))),
            ("Crawler.run(Schedule with repeat), no events", rate(ours(schedule, False))),
            ("Crawler.run(Schedule with repeat), events", rate(ours(schedule, True)))]
    ticks = [Step(1e-3, s.eps_rate) for s in steps[: count // 3]]

    def per_tick() -> None:  # the simulator node's path: one advance per tick
        crawler = Crawler(two)
        for s in ticks:
            crawler.advance(s.eps_rate, s.duration)

    def per_call() -> None:  # the crossing alone: the solver's call, no input checks
        advance = Crawler(two)._solver.advance
        for s in ticks:
            advance(s.eps_rate, s.duration, None)

    tick_new = best_of(per_tick, 5) / len(ticks)
    call_new = best_of(per_call, 5) / len(ticks)
    print(f"\ndefault paths, N=2 backward gait, {count:,} intervals (best of 7)")
    for name, r in rows:
        print(f"  {name:<50}{r:>14,.0f} int/s")
    print(f"  events cost (list):      {rows[0][1] / rows[1][1]:.2f}x   (goal <= 2x)")
    print(f"  events cost (Schedule):  {rows[2][1] / rows[3][1]:.2f}x")
    print(f"  repeat vs flat list:     {rows[2][1] / rows[0][1]:.2f}x the speed")
    print(f"  one 1 ms tick (the node's path): Crawler.advance {tick_new * 1e6:.2f} us, of "
          f"which the solver call {call_new * 1e6:.2f} us")

    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(sys.executable).with_name("crawler-ros")
        cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "crawler_ros.cli.main"]
        gait = Path(tmp) / "gait.yaml"
        gait.write_text("crawler: {stiffness: [1.0, 1.0], rest_length: [1.0, 1.0], "
                        "friction_forward: 1.0, friction_backward: 1.5}\n"
                        "gait: {name: backward, amplitude: 8.0, periods: 100000}\n")
        out = Path(tmp) / "out.json"

        def simulate_json() -> None:
            with out.open("w") as f:
                subprocess.run([*cmd, "simulate", str(gait), "--json"], stdout=f, check=True,
                               timeout=600)

        seconds = best_of(simulate_json, 1)
        print(f"\ncrawler-ros simulate --json, 1,000,001 events ({out.stat().st_size / 1e6:.0f} "
              f"MB): {seconds:.2f} s (the previous CLI: 14.8 s, issue 11)")
        flat = 20_000 if quick else 100_000
        header = ("crawler: {stiffness: [1.0], rest_length: [1.0], friction_forward: 1.0, "
                  "friction_backward: 1.5}\nschedule:\n")
        body = [f"  - {{duration: 0.1, eps_rate: [{(-1) ** i}.5]}}\n" for i in range(flat)]
        big = Path(tmp) / "flat.yaml"
        big.write_text(header + "".join(body))
        from crawler_ros.model import load_scenario

        ours_s = best_of(lambda: load_scenario(big), 1)
        import yaml

        fifth = header + "".join(body[: flat // 5])
        pure_s = best_of(lambda: yaml.load(fifth, Loader=yaml.SafeLoader), 1)  # noqa: S506
        print(f"YAML schedule of {flat:,} flat steps: load_scenario {ours_s:.2f} s; PyYAML's "
              f"pure-Python SafeLoader on {flat // 5:,} of them {pure_s:.2f} s "
              f"(x5 = {5 * pure_s:.1f} s)")
    points = 300
    period = gait_steps("backward", 8.0, 1.0)
    per_point = best_of(lambda: [run_periodic(two, period, 50) for _ in range(points)], 1)
    print(f"run_periodic (backward gait, periodic after 2 periods): "
          f"{per_point / points * 1e6:.0f} us per point")


def _atlas_batch(count: int) -> tuple[Any, ...]:
    """The columns of ``count`` points of the paper atlas's backward/forward gaits (F- across
    the hexagon and the triangle, amplitudes from below to far above the thresholds)."""
    rng = np.random.default_rng(7)
    fm = rng.uniform(1.02, 3.0, count)
    amp = rng.uniform(0.25, 10.0, count)
    phases = np.array([(0.0, -1.0), (1.0, 0.0), (-1.0, 1.0)])  # the backward gait
    ones = np.ones((count, 2))
    return (ones, ones, np.ones((count, 3)), np.repeat(fm[:, None], 3, axis=1),
            np.ones((count, 3)), amp[:, None, None] * phases[None])


def kernel_paths(quick: bool) -> dict[str, float]:
    """The kernel's paths through the public API of any tree of the package: intervals/s of
    ``Crawler.run`` (list, Schedule; events or not), microseconds per 1 ms tick of
    ``Crawler.advance``, per ``run_periodic`` point and per ``run_periodic_batch`` point
    (the iteration, as every tree has it; and the exact orbit where the tree has it)."""
    two = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    periods = 10_000 if quick else 50_000
    steps = gait_steps("backward", 8.0, 1.0) * periods
    schedule = gait_schedule("backward", 8.0, 1.0, periods)
    out: dict[str, float] = {}
    for name, what, events in (("run(list), no events", steps, False),
                               ("run(list), events", steps, True),
                               ("run(Schedule), no events", schedule, False),
                               ("run(Schedule), events", schedule, True)):
        out[name] = len(steps) / best_of(
            lambda what=what, events=events: Crawler(two, record_events=events).run(what), 5)
    ticks = [Step(1e-3, s.eps_rate) for s in steps[: len(steps) // 5]]

    def per_tick() -> None:
        crawler = Crawler(two)
        for s in ticks:
            crawler.advance(s.eps_rate, s.duration)

    out["advance, us per 1 ms tick"] = best_of(per_tick, 5) / len(ticks) * 1e6
    period = gait_steps("backward", 8.0, 1.0)
    exact = "exact" in inspect.signature(run_periodic).parameters
    modes = {"iteration": {"exact": False} if exact else {}}
    if exact:
        modes["exact orbit"] = {"exact": True}
    points = 300
    columns = _atlas_batch(2_000 if quick else 10_000)
    for mode, kw in modes.items():
        out[f"run_periodic, us per point ({mode})"] = best_of(
            lambda kw=kw: [run_periodic(two, period, 50, **kw) for _ in range(points)], 3
        ) / points * 1e6
        out[f"run_periodic_batch, us per point ({mode})"] = best_of(
            lambda kw=kw: run_periodic_batch(*columns, 60, **kw), 3) / len(columns[0]) * 1e6
    return out


def _worker(tree: Path | None, quick: bool) -> dict[str, float]:
    """``kernel_paths`` in a process of its own, importing the package from ``tree`` (None:
    this one): ``-P`` keeps the working directory off sys.path, PYTHONPATH names the tree."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(str(p) for p in (tree, ROOT) if p is not None)
    argv = [sys.executable, "-P", "-m", "bench.solver", "--worker"] + (["--quick"] * quick)
    done = subprocess.run(argv, env=env, capture_output=True, text=True, check=True,
                          timeout=1200)
    data = json.loads(done.stdout)
    want = (tree or ROOT).resolve()
    assert Path(data.pop("package")).resolve().is_relative_to(want), "wrong tree imported"
    return data


def compare(other: Path, rounds: int, quick: bool) -> None:
    """This tree against ``other``, interleaved: the medians of ``rounds`` runs each."""
    ours: dict[str, list[float]] = {}
    theirs: dict[str, list[float]] = {}
    for _ in range(rounds):  # bounded; interleaved so that load hits both alike
        for store, tree in ((theirs, other), (ours, None)):
            for k, v in _worker(tree, quick).items():
                store.setdefault(k, []).append(v)
    print(f"kernel paths, this tree against {other} (median of {rounds} interleaved rounds; "
          f"ratio > 1: this tree is faster)")
    print(f"  {'path':<48}{'this tree':>14}{'other':>14}{'ratio':>8}")
    for name, values in ours.items():
        a = statistics.median(values)
        b = statistics.median(theirs[name]) if name in theirs else None
        faster = b is None or "us per" not in name  # rates: higher is better; times: lower
        ratio = "" if b is None else f"{(a / b if faster else b / a):>8.2f}"
        other_text = "-" if b is None else f"{b:,.2f}"
        print(f"  {name:<48}{a:>14,.2f}{other_text:>14}{ratio}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a tenth of the intervals")
    parser.add_argument("--paths", action="store_true", help="only the default paths")
    parser.add_argument("--against", type=Path, metavar="DIR",
                        help="another source tree (extension built in place) to compare")
    parser.add_argument("--rounds", type=int, default=3, choices=range(1, 11))
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:  # one side of --against: JSON on stdout
        import crawler_ros

        print(json.dumps({"package": crawler_ros.__file__, **kernel_paths(args.quick)}))
        return 0
    if args.against:
        compare(args.against.resolve(), args.rounds, args.quick)
        return 0
    if args.paths:
        default_paths(args.quick)
        return 0
    scale = 1 if not args.quick else 0
    rows = []
    for name, params, steps, prefix in workloads(max(scale, 1)):
        if args.quick:
            steps = steps[: max(prefix, len(steps) // 10)]
        exact_s = time_exact(params, steps, compiled=True)
        python_s = time_exact(params, steps[: max(prefix, len(steps) // 4)], compiled=False)
        stepper_s, dt, error, reached = time_stepper(params, steps[:prefix])
        rows.append((name, len(steps), 1.0 / exact_s, 1.0 / python_s, stepper_s / exact_s, dt,
                     error, reached))
    print(f"exact solver vs incremental time-stepper (L-BFGS-B), accuracy target {ACCURACY:g}")
    print(f"{'workload':<22}{'intervals':>10}{'exact int/s':>14}{'python int/s':>14}"
          f"{'stepper dt':>12}{'stepper err':>13}{'ratio':>10}")
    for name, count, rate, py_rate, ratio, dt, error, reached in rows:
        mark = "" if reached else " (>)"  # stepper never reached the accuracy: lower bound
        print(f"{name:<22}{count:>10}{rate:>14,.0f}{py_rate:>14,.0f}{dt:>12g}{error:>13.1e}"
              f"{ratio:>10,.0f}{mark}")
    print("exact = the compiled solver; python = the pure-Python oracle of test/oracle")
    print("ratio = stepper seconds per interval / exact seconds per interval, same run")
    default_paths(args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
