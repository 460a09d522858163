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
``repeat`` against the same steps as a flat list; the previous kernel (rebuilt from git
``OLD_KERNEL_COMMIT``: a 13-tuple model and 15 arguments per call, one Event object per
event) on the same intervals; ``crawler-ros simulate --json`` of 1M events, seconds; a YAML
schedule of 1e5 flat steps, seconds, against PyYAML's pure-Python safe loader on a fifth of
it; ``run_periodic`` per sweep point.
Everything is single-threaded; run it with ``python bench/solver.py`` (``--quick`` for a
shorter run, ``--paths`` for the default paths only).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import random
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core, for both sides
os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from oracle import OracleCrawler  # noqa: E402
from reference import IncrementalStepper  # noqa: E402

from crawler_ros.model import (  # noqa: E402
    Bound,
    Crawler,
    CrawlerParams,
    Event,
    Slip,
    StasisDomain,
    Step,
    gait_schedule,
)
from crawler_ros.model.evolution import MAX_EVENTS_PER_LEG, SNAP, TIE  # noqa: E402
from crawler_ros.model.periodic import run_periodic  # noqa: E402
from crawler_ros.model.strategies import gait_steps  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: The last commit with the previous kernel (two copies of the algorithm, a tuple per call).
OLD_KERNEL_COMMIT = "6ebd964"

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


def old_kernel(tmp: Path):  # type: ignore[no-untyped-def]
    """The previous compiled kernel, built from git into ``tmp``; None if that fails."""
    src = tmp / "_kernel.c"
    try:
        src.write_bytes(subprocess.run(
            ["git", "show", f"{OLD_KERNEL_COMMIT}:crawler_ros/model/_kernel.c"], cwd=ROOT,
            capture_output=True, check=True, timeout=60).stdout)
        so = tmp / ("_kernel" + sysconfig.get_config_var("EXT_SUFFIX"))
        subprocess.run(["gcc", "-O2", "-ffp-contract=off", "-shared", "-fPIC",
                        f"-I{sysconfig.get_paths()['include']}", str(src), "-o", str(so)],
                       check=True, capture_output=True, timeout=120)
    except (OSError, subprocess.SubprocessError):
        return None
    spec = importlib.util.spec_from_file_location("_kernel", so)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_old(kernel, params: CrawlerParams, steps: list[Step], events: bool,  # type: ignore[no-untyped-def]
            batch: int = 4096) -> int:
    """Play ``steps`` as the previous Crawler did: batches of 4096 (``advance``: 1), the
    whole state crossing into C and back each call."""
    domain = StasisDomain(params)
    model = (params.spring, params.stiffness, params.rest_length, params.friction_forward,
             params.friction_backward, domain.lower, domain.upper, SNAP * params.force_scale,
             TIE, MAX_EVENTS_PER_LEG * params.legs + 2,
             (Bound.BACKWARD, Bound.NONE, Bound.FORWARD),
             (Slip.BACKWARD, Slip.STILL, Slip.FORWARD), Event)
    eps, legs = [0.0] * params.segments, list(params.reference_positions)
    tension = list(params.tension(legs, eps))
    state = (0.0, 0.0, 0.0, 0, True, True, domain.active(tension),
             (Slip.STILL,) * params.legs, (0.0,) * params.legs)
    log: list[Event] | None = [] if events else None
    for i in range(0, len(steps), batch):
        out = kernel.run(model, eps, legs, tension, *state, steps[i:i + batch], log)
        state = out[1:]
    return int(state[3])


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
    tick_old = None
    with tempfile.TemporaryDirectory() as tmp:
        old = old_kernel(Path(tmp))
        if old is not None:
            rows += [(f"previous kernel ({OLD_KERNEL_COMMIT}), no events",
                      rate(lambda: run_old(old, two, steps, False))),
                     (f"previous kernel ({OLD_KERNEL_COMMIT}), Event objects",
                      rate(lambda: run_old(old, two, steps, True)))]
            tick_old = best_of(lambda: run_old(old, two, ticks, True, batch=1), 5) / len(ticks)
    print(f"\ndefault paths, N=2 backward gait, {count:,} intervals (best of 7)")
    for name, r in rows:
        print(f"  {name:<50}{r:>14,.0f} int/s")
    print(f"  events cost (list):      {rows[0][1] / rows[1][1]:.2f}x   (goal <= 2x)")
    print(f"  events cost (Schedule):  {rows[2][1] / rows[3][1]:.2f}x")
    print(f"  repeat vs flat list:     {rows[2][1] / rows[0][1]:.2f}x the speed")
    if old is not None:
        print(f"  vs previous kernel:      {rows[0][1] / rows[4][1]:.2f}x without events, "
              f"{rows[1][1] / rows[5][1]:.2f}x with")
    print(f"  one 1 ms tick (the node's path): Crawler.advance {tick_new * 1e6:.2f} us, of "
          f"which the solver call {call_new * 1e6:.2f} us"
          + ("" if tick_old is None else
             f"; the previous kernel's call (kernel.run of one step, the state crossing "
             f"both ways) {tick_old * 1e6:.2f} us ({tick_old / call_new:.1f}x the new call)"))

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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a tenth of the intervals")
    parser.add_argument("--paths", action="store_true", help="only the default paths")
    args = parser.parse_args()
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
