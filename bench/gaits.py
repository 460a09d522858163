"""Displacement per period and per unit actuation stroke, open vs closed loop, measured.

Runs every gait offline with the exact solver at tick resolution (dt = 10 ms, as the nodes
in lock-step at 100 Hz), for three amplitudes, on the paper's crawler (k = L = 1, F+ = 1,
F- = 1.5). The stroke is the total variation of eps actually applied, measured per period
once the motion is periodic. ``python -m bench.gaits [--markdown]`` from the repository
root; ``--smoke``: one amplitude.
"""

from __future__ import annotations

import argparse
import sys

from crawler_ros.control import CalibratedGait, PhaseTable
from crawler_ros.model import Crawler, CrawlerParams
from crawler_ros.model.strategies import gait_steps

from .measure import measured

PARAMS = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
TAU = 0.5
DT = 0.01
SETTLE, MEASURE = 3, 2


def open_loop(gait: str, amplitude: float) -> tuple[float, float]:
    table = PhaseTable(gait_steps(gait, amplitude, TAU), 0)
    crawler = Crawler(PARAMS, record_events=False)
    ticks = round(table.period_ns / 1e7)
    marks, stroke = [], 0.0
    for k in range((SETTLE + MEASURE) * ticks + 1):
        if k % ticks == 0:
            marks.append((crawler.legs[0], stroke))
        at = table.at(k * 10_000_000)
        assert at is not None
        crawler.advance(at.rate, DT)
        stroke += sum(abs(r) for r in at.rate) * DT
    (x0, s0), (x1, s1) = marks[SETTLE], marks[SETTLE + MEASURE]
    return (x1 - x0) / MEASURE, (s1 - s0) / MEASURE


def closed_loop(gait: str, amplitude: float) -> tuple[float, float]:
    steps = gait_steps(gait, amplitude, TAU)
    direction = 1 if gait == "forward" else -1
    ctl = CalibratedGait(PARAMS, PhaseTable(steps).stroke_per_period(),
                         max(max(abs(r) for r in s.eps_rate) for s in steps), direction)
    crawler = Crawler(PARAMS, record_events=False)
    marks: dict[int, tuple[float, float]] = {}
    stroke = 0.0
    for _ in range(200_000):  # bounded
        if ctl.period not in marks:
            marks[ctl.period] = (crawler.legs[0], stroke)
        if ctl.period > SETTLE + MEASURE:
            break
        rate = ctl.rate(crawler.tension, DT)
        crawler.advance(rate, DT)
        stroke += sum(abs(r) for r in rate) * DT
    (x0, s0), (x1, s1) = marks[SETTLE], marks[SETTLE + MEASURE]
    return (x1 - x0) / MEASURE, (s1 - s0) / MEASURE


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--smoke", action="store_true", help="one amplitude (8)")
    args = parser.parse_args()
    rows = []
    for amplitude in (8.0,) if args.smoke else (5.0, 8.0, 12.0):
        for gait in ("backward", "forward", "both_ways", "both_ways_reverse", "lean"):
            d, s = open_loop(gait, amplitude)
            rows.append((gait, "open", amplitude, d, measured(s, f"the stroke of {gait}")))
        for gait in ("backward", "forward"):
            d, s = closed_loop(gait, amplitude)
            rows.append((gait, "closed (calibrated)", amplitude, d,
                         measured(s, f"the closed-loop stroke of {gait}")))
    if args.markdown:
        print("| gait | loop | amplitude | displacement / period | stroke / period "
              "| displacement / stroke |")
        print("|---|---|---|---|---|---|")
        for g, loop, a, d, s in rows:
            print(f"| {g} | {loop} | {a:g} | {d:+.4f} | {s:.4f} | {d / s:+.4f} |")
    else:
        print(f"{'gait':<20}{'loop':<21}{'amp':>5}{'disp/period':>13}{'stroke':>9}"
              f"{'disp/stroke':>13}")
        for g, loop, a, d, s in rows:
            print(f"{g:<20}{loop:<21}{a:>5g}{d:>+13.4f}{s:>9.4f}{d / s:>+13.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
