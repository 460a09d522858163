"""``crawler-ros simulate``: run a schedule file through the exact solver, offline."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import TextIO

from .. import stopping
from ..model import Crawler, CrawlerState, Face, ModelError, Scenario, initial_state, load_scenario
from ..model.events import write_event_items
from ..model.polytope import stasis_margin
from .progress import Progress, add_option

#: Constant-rate intervals a run may hold: about 3 to 4 minutes at the measured 5M/s.
MAX_INTERVALS = 1_000_000_000
#: The speed quoted when a schedule is refused (N = 2, measured by bench/solver.py).
QUOTED_RATE = 5e6


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``simulate`` sub-command."""
    p = sub.add_parser("simulate", help="run a schedule file through the exact solver",
                       description="Run a YAML/JSON schedule file through the exact solver. "
                                   "Ctrl-C (SIGINT), SIGTERM or SIGHUP stops it with a partial "
                                   "summary (exit 130, 143, 129).")
    p.add_argument("schedule", type=Path, help="schedule file (YAML, or JSON by suffix)")
    p.add_argument("--json", action="store_true", help="print one JSON object to stdout")
    p.add_argument("--trace", type=Path, metavar="FILE.csv",
                   help="write the state after every stretch of constant motion to a new CSV "
                        "file")
    p.add_argument("--force", action="store_true",
                   help="let --trace replace an existing file (never the schedule itself, "
                        "never through a symlink)")
    add_option(p)
    p.add_argument("--periodic", action="store_true",
                   help="print the limit cycle of the schedule's repeated body instead: its "
                        "last top-level repeat is one period (the steps before it are played "
                        "once first, the ones after it are not), played until periodic, at "
                        "most its count times, the orbit solved exactly")
    p.set_defaults(func=run)


def result_dict(crawler: Crawler, initial_legs: tuple[float, ...]) -> dict[str, object]:
    """The final state as a JSON-friendly dict (events not included: see ``EventSpool``)."""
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
        "energy": {"stored": s.energy.stored, "dissipated": s.energy.dissipated,
                   "work": s.energy.work, "initial": s.energy.initial,
                   "imbalance": s.energy.imbalance},
    }


def margin_dict(scenario: Scenario) -> dict[str, object] | None:
    """A run in which no leg slid: how far the tensions stayed inside K
    (``model.stasis_margin``), and what would move the crawler; None if not computed."""
    params = scenario.params
    eps0, legs0 = initial_state(params, scenario.eps, scenario.legs)
    m = stasis_margin(params, eps0, legs0,
                      ((s.duration, s.eps_rate) for s in scenario.schedule.steps()))
    if m is None:
        return None
    finite = math.isfinite(m.scale)  # inf: no stroke loads a leg (strict JSON: null)
    out: dict[str, object] = {"ratio": m.ratio, "leg": m.leg + 1,
                              "face": Face(m.leg, m.bound).name,
                              "scale": m.scale if finite else None}
    if scenario.amplitude is not None and finite:
        out["amplitude"] = scenario.amplitude * m.scale
    return out


def margin_text(m: dict[str, object] | None) -> str:
    """The hint for a run that moved nothing (one line)."""
    if m is None:
        return "no leg slid (the schedule is too long to say by how much)"
    text = (f"no leg slid: the largest friction force reached {m['ratio']:.3g} of its bound "
            f"(leg {m['leg']}, face {m['face']}); ")
    if "amplitude" in m:
        return text + f"amplitudes below about {m['amplitude']:.4g} do not move this crawler"
    if m["scale"] is None:
        return text + "no stroke of this schedule loads a leg"
    return text + f"the strokes would have to grow by a factor of about {m['scale']:.3g}"


def check_finite(result: dict[str, object]) -> None:
    """ModelError if a number of ``result`` is not finite (strict JSON has no NaN/Infinity)."""
    def walk(where: str, v: object) -> None:
        if isinstance(v, float) and not math.isfinite(v):
            raise ModelError("results", f"{where} is {v!r}: the inputs overflow float64")
        if isinstance(v, dict):
            for k, x in v.items():
                walk(f"{where}.{k}" if where else k, x)
        elif isinstance(v, list):
            for i, x in enumerate(v):
                walk(f"{where}[{i}]", x)

    walk("", result)


class EventSpool:
    """The run's events as JSON text, moved out of the solver every few thousand intervals.

    Memory stays bounded whatever the run's length: the text goes to a temporary file past
    64 MB, and reaches stdout only once the run has ended well (never half an object).
    """

    def __init__(self, crawler: Crawler) -> None:
        self.crawler = crawler
        self.file = tempfile.SpooledTemporaryFile(max_size=64 << 20, mode="w+",
                                                  encoding="utf-8")
        self.count = 0

    def drain(self) -> None:
        """Move the events recorded so far into the spool."""
        log = self.crawler.events
        if len(log):
            if self.count:
                self.file.write(", ")
            self.count += write_event_items(log, self.file)
            log.clear()

    def write_json(self, result: dict[str, object], out: TextIO) -> None:
        """``result`` plus ``events`` (every event of the run) as one strict JSON object."""
        self.drain()
        head = json.dumps(result, allow_nan=False)
        out.write(head[:-1] + ', "events": [')
        self.file.seek(0)
        shutil.copyfileobj(self.file, out, 1 << 20)
        out.write("]}\n")
        self.file.close()


class TraceWriter:
    """CSV rows at the start and after every stretch of constant motion."""

    def __init__(self, stream: TextIO, crawler: Crawler) -> None:
        n = crawler.params.segments
        self.writer = csv.writer(stream)
        self.writer.writerow(
            ["time", *(f"eps_{i + 1}" for i in range(n)), *(f"eps_rate_{i + 1}" for i in range(n)),
             *(f"tension_{i + 1}" for i in range(n)), *(f"leg_{j + 1}" for j in range(n + 1)),
             *(f"velocity_{j + 1}" for j in range(n + 1)), "regime"])
        self.time: float | None = None
        self.row(0.0, crawler)

    def row(self, _t0: float, c: Crawler) -> None:
        """Append the crawler's current state."""
        self.writer.writerow([repr(c.time), *map(repr, c.eps), *map(repr, c.eps_rate),
                              *map(repr, c.tension), *map(repr, c.legs),
                              *map(repr, c.velocity), c.regime.code])
        self.time = c.time

    def last(self, c: Crawler) -> None:
        """The state where an interrupted run stopped, unless it is the last row already."""
        if c.time != self.time:
            self.row(0.0, c)


def open_trace(path: Path, schedule: Path, force: bool) -> TextIO:
    """A new file at ``path`` for writing; never through a symlink, never the schedule.

    Without ``force`` an existing file is refused (O_EXCL); with it, replaced, unless it is
    the schedule file itself (checked on the opened file, so no race can swap it in).
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    if not force:
        flags |= os.O_EXCL
    if os.path.islink(path):  # O_NOFOLLOW refuses it too, this only says it clearly
        raise ModelError("trace", f"{path} is a symbolic link; not followed")
    try:
        fd = os.open(path, flags, 0o644)
    except FileExistsError:
        raise ModelError("trace", f"{path} exists; pass --force to replace it") from None
    except OSError as e:
        if os.path.islink(path):
            raise ModelError("trace", f"{path} is a symbolic link; not followed") from None
        raise ModelError("trace", f"cannot create {path}: {e.strerror or e}") from None
    try:
        st = os.fstat(fd)
        try:
            src = os.stat(schedule)
        except OSError:
            src = None
        if src is not None and (st.st_dev, st.st_ino) == (src.st_dev, src.st_ino):
            raise ModelError("trace", f"{path} is the schedule file; refusing to overwrite it")
        os.ftruncate(fd, 0)
        return os.fdopen(fd, "w", newline="", encoding="utf-8")
    except BaseException:
        os.close(fd)
        raise


def check_size(scenario: Scenario) -> int:
    """The number of constant-rate intervals, or ModelError if it cannot finish in time."""
    total = scenario.schedule.step_count
    if total > MAX_INTERVALS:
        hours = total / QUOTED_RATE / 3600
        raise ModelError("schedule", f"{total:.3g} constant-rate intervals, about {hours:,.3g} "
                                     f"h at {QUOTED_RATE:.0e} intervals/s; at most "
                                     f"{MAX_INTERVALS:.0e} per run")
    return total


def run(args: argparse.Namespace) -> int:
    """Entry point of ``crawler-ros simulate``."""
    scenario = load_scenario(args.schedule)
    total = check_size(scenario)
    if args.periodic:
        return run_periodic_cycle(args, scenario)
    # only the JSON lists every event; the summary needs their count
    crawler = scenario.crawler(record_events=args.json)
    initial_legs = tuple(crawler.legs)
    progress = Progress(total, "simulate", unit="intervals", enabled=args.progress)
    spool = EventSpool(crawler) if args.json else None
    trace = open_trace(args.trace, args.schedule, args.force) if args.trace else None

    def on_progress(done: int) -> None:
        progress.update(done)
        if spool is not None:
            with stopping.deferred():  # never half an event in the spool
                spool.drain()
            stopping.check()

    interrupted: int | None = None  # the stop signal that cut the run short
    writer: TraceWriter | None = None
    try:
        writer = TraceWriter(trace, crawler) if trace is not None else None
        crawler.run(scenario.schedule, on_segment=writer.row if writer is not None else None,
                    on_progress=on_progress)
        progress.update(total)
    except KeyboardInterrupt as e:  # the solver stops between steps: the state is consistent
        interrupted = stopping.signal_of(e)
    with stopping.deferred():  # the trace is finished whatever comes now
        progress.close()
        if trace is not None:
            if interrupted is not None and writer is not None:
                writer.last(crawler)  # the state where the run stopped
            trace.close()
    if interrupted is None:
        stopping.check()  # a signal while the files were finished: the run was complete
    result = result_dict(crawler, initial_legs)
    if interrupted is None and crawler.event_count == 0:
        result["stasis_margin"] = margin_dict(scenario)
    check_finite(result)
    if interrupted is not None:
        result["interrupted"] = True
    if spool is not None:
        spool.write_json(result, sys.stdout)
    else:
        print_summary(result, sys.stdout)
    if interrupted is not None:
        kept = (f"; the trace {args.trace} holds the run up to there" if writer is not None
                else f"; the trace {args.trace} is empty" if trace is not None else "")
        print(f"crawler-ros: interrupted at t = {crawler.time:.6g} s "
              f"({stopping.signal_name(interrupted)}); the summary is partial{kept}",
              file=sys.stderr)
        return stopping.exit_status(interrupted)
    return 0


def print_summary(r: dict[str, object], out: TextIO) -> None:
    """A few readable lines."""
    e, faces = r["energy"], r["faces"]
    assert isinstance(e, dict) and isinstance(faces, list)

    def vec(v: object) -> str:
        assert isinstance(v, list)
        return "[" + ", ".join(f"{x:.6g}" for x in v) + "]"

    stopped = "  (interrupted)" if r.get("interrupted") else ""
    out.write(f"time          {r['time']:.6g} s{stopped}\n")
    out.write(f"legs          {vec(r['legs'])}\n")
    out.write(f"displacement  {r['displacement']:.6g} (mean over legs)\n")
    out.write(f"eps           {vec(r['eps'])}\n")
    out.write(f"tension       {vec(r['tension'])}\n")
    out.write(f"regime        {r['regime']}  faces: {', '.join(faces) or 'none'}"
              f"{'' if r['unique'] else '  (leg motion was not unique at some moment)'}\n")
    out.write(f"events        {r['event_count']}\n")
    out.write(f"energy        stored {e['stored']:.6g}, dissipated {e['dissipated']:.6g}, "
              f"work {e['work']:.6g} (imbalance {e['imbalance']:.2g})\n")
    if "stasis_margin" in r:
        margin = r["stasis_margin"]
        assert margin is None or isinstance(margin, dict)
        out.write(f"hint          {margin_text(margin)}\n")


def periodic_dict(scenario: Scenario) -> dict[str, object]:
    """The limit cycle of the schedule's repeated body (``periodic.run_periodic``) as a
    JSON-friendly dict: the result columns, the repeat's count and steps per period."""
    from ..model.periodic import repeated_body, run_periodic

    _, period, count = repeated_body(scenario.schedule)
    r = run_periodic(scenario.params, scenario.schedule, eps0=scenario.eps, legs0=scenario.legs)
    return {**dataclasses.asdict(r), "max_periods": count, "steps_per_period": len(period)}


def run_periodic_cycle(args: argparse.Namespace, scenario: Scenario) -> int:
    """``--periodic``: the limit cycle, in text or as one JSON object."""
    if args.trace:
        raise ModelError("--periodic", "prints the limit cycle only; --trace is for a run")
    try:
        result = periodic_dict(scenario)
    except KeyboardInterrupt:
        print("crawler-ros: interrupted; no limit cycle", file=sys.stderr)
        return 130
    check_finite(result)
    if args.json:
        sys.stdout.write(json.dumps(result, allow_nan=False) + "\n")
    else:
        print_cycle(result, sys.stdout)
    return 0


def print_cycle(r: dict[str, object], out: TextIO) -> None:
    """The limit cycle in a few readable lines."""
    if not r["periodic"]:
        out.write(f"not periodic within {r['max_periods']} periods (the repeat's count); the "
                  f"last period:\n")
    how = ("solved exactly" if r["orbit_exact"] else "found by iteration" if r["periodic"]
           else "")
    out.write(f"displacement  {r['displacement_per_period']:.6g} per period (mean over legs)"
              f"{'  ' + how if how else ''}\n")
    rho = r["contraction"]
    assert rho is None or isinstance(rho, float)
    family = ("  (1: a family of periodic orbits, not isolated)"
              if r["periodic"] and not r["orbit_exact"] and rho is not None
              and rho > 1.0 - 1e-9 else "")
    out.write(f"contraction   {'-' if rho is None else f'{rho:.6g}'}{family}\n")
    to = r["periods_to_periodic"]
    out.write(f"periods       {'-' if to is None else to} before the orbit's piece, "
              f"{r['periods_run']} played ({r['steps_per_period']} steps each)\n")
    out.write(f"events        {r['events_per_period']} per period"
              f"{'' if r['unique'] else '  (leg motion was not unique at some moment)'}\n")
    out.write(f"dissipated    {r['dissipated_per_period']:.6g} per period, stroke "
              f"{r['stroke_per_period']:.6g}\n")
