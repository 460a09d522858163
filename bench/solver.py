"""Benchmark: the exact solver against a generic incremental time-stepper, in one run.

For each workload it measures eps-rate intervals per second of the exact solver (its compiled
kernel, and the pure-Python reference it mirrors), then runs
the independent incremental-minimisation stepper (test/reference.py: scipy L-BFGS-B on each
step) on a prefix of the same history with ever smaller steps until its leg positions agree
with the exact ones to 1e-6, and prints the time per interval of both and their ratio. The
prefixes are long enough to hold corners of K inside steps (where a time-stepper is first
order), as a whole history does.
Everything is single-threaded; run it with ``python bench/solver.py`` (``--quick`` for a
shorter run).
"""

from __future__ import annotations

import argparse
import os
import random
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core, for both sides
os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from oracle import OracleCrawler  # noqa: E402
from reference import IncrementalStepper  # noqa: E402

from crawler_ros.model import Crawler, CrawlerParams, Step  # noqa: E402
from crawler_ros.model.strategies import gait_steps  # noqa: E402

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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a tenth of the intervals")
    args = parser.parse_args()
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
