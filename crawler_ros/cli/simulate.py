"""``crawler-ros simulate``: run a schedule file through the exact solver, offline."""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import TextIO

from ..model import Crawler, CrawlerState, Scenario, load_scenario
from .progress import Progress


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register the ``simulate`` sub-command."""
    p = sub.add_parser("simulate", help="run a schedule file through the exact solver",
                       description="Run a YAML/JSON schedule file through the exact solver.")
    p.add_argument("schedule", type=Path, help="schedule file (YAML, or JSON by suffix)")
    p.add_argument("--json", action="store_true", help="print one JSON object to stdout")
    p.add_argument("--trace", type=Path, metavar="FILE.csv",
                   help="write the state after every stretch of constant motion to a CSV file")
    p.set_defaults(func=run)


def result_dict(crawler: Crawler, initial_legs: tuple[float, ...]) -> dict[str, object]:
    """The final state as a JSON-friendly dict."""
    s: CrawlerState = crawler.state()
    n1 = len(s.legs)
    return {
        "time": s.time,
        "legs": list(s.legs),
        "displacement": sum(b - a for a, b in zip(initial_legs, s.legs)) / n1,
        "eps": list(s.eps),
        "tension": list(s.tension),
        "friction": list(s.friction),
        "regime": s.regime.code,
        "faces": [f.name for f in s.regime.faces],
        "unique": crawler.unique,
        "event_count": crawler.event_count,
        "events": [e.as_dict() for e in crawler.events],
        "energy": {"stored": s.energy.stored, "dissipated": s.energy.dissipated,
                   "work": s.energy.work, "initial": s.energy.initial,
                   "imbalance": s.energy.imbalance},
    }


class TraceWriter:
    """CSV rows at the start, after every stretch of constant motion, and at step ends."""

    def __init__(self, stream: TextIO, crawler: Crawler) -> None:
        n = crawler.params.segments
        self.writer = csv.writer(stream)
        self.writer.writerow(
            ["time", *(f"eps_{i + 1}" for i in range(n)), *(f"eps_rate_{i + 1}" for i in range(n)),
             *(f"tension_{i + 1}" for i in range(n)), *(f"leg_{j + 1}" for j in range(n + 1)),
             *(f"velocity_{j + 1}" for j in range(n + 1)), "regime"])
        self.row(0.0, crawler)

    def row(self, _t0: float, c: Crawler) -> None:
        """Append the crawler's current state."""
        self.writer.writerow([repr(c.time), *map(repr, c.eps), *map(repr, c.eps_rate),
                              *map(repr, c.tension), *map(repr, c.legs),
                              *map(repr, c.velocity), c.regime.code])


def simulate(scenario: Scenario, trace: TextIO | None = None,
             progress: Progress | None = None, record_events: bool = True) -> Crawler:
    """Run ``scenario``; optionally trace it and report progress."""
    crawler = scenario.crawler(record_events=record_events)
    writer = TraceWriter(trace, crawler) if trace is not None else None
    crawler.run(scenario.schedule, on_segment=writer.row if writer is not None else None,
                on_progress=progress.update if progress is not None else None)
    return crawler


def run(args: argparse.Namespace) -> int:
    """Entry point of ``crawler-ros simulate``."""
    scenario = load_scenario(args.schedule)
    progress = Progress(scenario.schedule.step_count, "simulate")
    initial_legs = tuple(scenario.crawler(record_events=False).legs)
    # only the JSON lists every event; the summary needs their count
    if args.trace is not None:
        with open(args.trace, "w", newline="", encoding="utf-8") as f:
            crawler = simulate(scenario, f, progress, record_events=args.json)
    else:
        crawler = simulate(scenario, None, progress, record_events=args.json)
    progress.close()
    result = result_dict(crawler, initial_legs)
    if args.json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        print_summary(result, sys.stdout)
    return 0


def print_summary(r: dict[str, object], out: TextIO) -> None:
    """A few readable lines."""
    e = r["energy"]
    assert isinstance(e, dict)

    def vec(v: object) -> str:
        assert isinstance(v, list)
        return "[" + ", ".join(f"{x:.6g}" for x in v) + "]"

    out.write(f"time          {r['time']:.6g} s\n")
    out.write(f"legs          {vec(r['legs'])}\n")
    out.write(f"displacement  {r['displacement']:.6g} (mean over legs)\n")
    out.write(f"eps           {vec(r['eps'])}\n")
    out.write(f"tension       {vec(r['tension'])}\n")
    out.write(f"regime        {r['regime']}  faces: {', '.join(r['faces']) or 'none'}"  # type: ignore[arg-type]
              f"{'' if r['unique'] else '  (leg motion was not unique at some moment)'}\n")
    out.write(f"events        {r['event_count']}\n")
    out.write(f"energy        stored {e['stored']:.6g}, dissipated {e['dissipated']:.6g}, "
              f"work {e['work']:.6g} (imbalance {e['imbalance']:.2g})\n")
