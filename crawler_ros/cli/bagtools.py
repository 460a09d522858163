"""``crawler-ros info | resim | export | repair``: offline tools on recorded runs.

Every bag is hostile input (see ``crawler_ros.bag``): a bad one is one line and exit 2. No
command writes empty output: a run without crawler states is an error, and a bag with
several crawlers asks for ``--namespace``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path

from .. import outputs
from ..analysis import Run, call_summary, load_calls, load_run, resimulate, wrong_types
from ..bag import BagError, BagReader, repair_bag
from ..timebase import seconds
from .progress import Progress, add_option

RESIM_TOLERANCE = 1e-9
#: Calls listed by ``info`` (the count says how many there are).
CALLS_SHOWN = 50
#: Characters that make a spreadsheet read a text cell as a formula (OWASP's list).
FORMULA_START = ("=", "+", "-", "@", "\t", "\r")

RAW = argparse.RawDescriptionHelpFormatter
NAMESPACE_HELP = ("crawler namespace, e.g. /robot1 (default: the bag's only crawler; a bag "
                  "with several lists them)")


def add_parsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the bag sub-commands."""
    p = sub.add_parser(
        "info", help="topics, types, counts, duration, compression of a run",
        formatter_class=RAW,
        description="Print what a recorded run holds: files, duration, message count,\n"
                    "compression, every topic with its count and type, and the service calls\n"
                    "and action goals that changed the run (state/calls). A recording that\n"
                    "was interrupted is reported as such, with the command that completes it.",
        epilog="examples:\n  crawler-ros info runs/demo_20261214-101500\n"
               "  crawler-ros info runs/demo_20261214-101500/demo_20261214-101500_0.mcap")
    p.add_argument("run", type=Path, help="bag directory or .mcap file")
    p.set_defaults(func=info)
    p = sub.add_parser(
        "resim", help="re-simulate a run from its recorded rates; compare",
        formatter_class=RAW,
        description="Re-simulate a recorded run with the exact solver from its recorded eps\n"
                    "rates and stamps (and, where a tick's rate changed inside it, its exact\n"
                    "pieces: state/pieces), across resets and time resets, and compare with\n"
                    "the recorded legs and tensions.\n"
                    f"Exit 0 when the largest deviation is within {RESIM_TOLERANCE:g}, "
                    "1 above it, 2 if the run cannot be read.",
        epilog="examples:\n  crawler-ros resim runs/demo_20261214-101500\n"
               "  crawler-ros resim runs/two_crawlers --namespace /robot1")
    p.add_argument("run", type=Path, help="bag directory or .mcap file")
    p.add_argument("--namespace", default=None, help=NAMESPACE_HELP)
    p.set_defaults(func=resim)
    p = sub.add_parser(
        "export", help="write the crawler topics of a run as CSV files",
        formatter_class=RAW,
        description="Write the crawler topics of a run as CSV files in DIR: legs.csv,\n"
                    "segments.csv and regime.csv, all on one time base, the simulation's\n"
                    "(stamp_ns: the states' header stamps). Existing files are never\n"
                    "overwritten. Text cells that a spreadsheet would read as a formula\n"
                    "(starting with = + - @, tab or CR; regime codes like -+0 too) are\n"
                    "prefixed with ' ; numbers are written as numbers.",
        epilog="examples:\n  crawler-ros export runs/demo_20261214-101500 --csv out/\n"
               "  crawler-ros export runs/two_crawlers --namespace /robot2 --csv out2/")
    p.add_argument("run", type=Path, help="bag directory or .mcap file")
    p.add_argument("--csv", type=Path, required=True, metavar="DIR",
                   help="directory for the CSV files (created if missing)")
    p.add_argument("--namespace", default=None, help=NAMESPACE_HELP)
    p.set_defaults(func=export)
    p = sub.add_parser(
        "repair", help="make an interrupted recording a complete bag again",
        formatter_class=RAW,
        description="Complete a recording that was interrupted (SIGKILL, power loss, full\n"
                    "disk). Every readable message is kept; each repaired file is written\n"
                    "beside the original, synced, then renamed over it, and the original is\n"
                    "kept as <file>.broken. A complete bag is never changed. If repair fails\n"
                    "(a full disk), the bag is left as it was and repair can be run again, or\n"
                    "with --output on another disk (the original is then not touched).",
        epilog="examples:\n  crawler-ros repair runs/crawler_20261214-101500\n"
               "  crawler-ros repair runs/crawler_20261214-101500 --output /mnt/usb/fixed")
    p.add_argument("run", type=Path, help="bag directory")
    p.add_argument("--output", type=Path, default=None, metavar="DIR",
                   help="write the repaired bag into this new directory instead")
    add_option(p)
    p.set_defaults(func=repair)


def info(args: argparse.Namespace) -> int:
    """Print what a bag holds."""
    reader = BagReader(args.run)
    topics = reader.topics()
    start, end = reader.start_ns or 0, reader.end_ns or 0
    print(f"bag:          {args.run}")
    print(f"files:        {', '.join(f.name for f in reader.files)}")
    print(f"duration:     {seconds(end - start):.3f} s")
    print(f"messages:     {sum(t.count for t in topics.values())}")
    print(f"compression:  {', '.join(sorted(reader.compression)) or 'none'}")
    width = max((len(printable(t)) for t in topics), default=5)
    print("topics:")
    for name, t in sorted(topics.items()):
        print(f"  {printable(name):<{width}}  {t.count:>8}  {printable(t.type)}")
    calls = load_calls(reader, limit=CALLS_SHOWN + 1)
    if calls:
        total = sum(t.count for n, t in topics.items() if n.endswith("/state/calls"))
        print(f"calls:        {total} (service calls and action goals, state/calls)")
        for ns, record in calls[:CALLS_SHOWN]:
            print(f"  {printable(ns or '/')}  {printable(call_summary(record))}")
        if total > CALLS_SHOWN:
            print(f"  ... {total - CALLS_SHOWN} more")
    wrong = wrong_types(reader)
    if wrong:  # listed as they are, but said: plot, resim, export and view refuse them
        more = f" and {len(wrong) - 3} more" if len(wrong) > 3 else ""
        print(f"crawler-ros: warning: {'; '.join(wrong[:3])}{more}: the wrong type for a "
              "crawler topic (plot, resim, export and view refuse it)", file=sys.stderr)
    return 0


def printable(text: str, limit: int = 200) -> str:
    """A name from a bag, safe for a terminal (no control characters), bounded."""
    shown = "".join(c if c.isprintable() else "?" for c in text[:limit])
    return shown + ("..." if len(text) > limit else "")


def _states(run: Run, where: Path) -> None:
    if not run.legs or not run.segments:
        missing = "state/legs" if not run.legs else "state/segments"
        raise BagError(f"{where}: no {missing} messages of the crawler "
                       f"{run.namespace or '/'}; nothing to write")


def resim(args: argparse.Namespace) -> int:
    """Re-simulate and report the largest deviation; exit 1 above the tolerance."""
    run = load_run(args.run, args.namespace)
    _states(run, args.run)
    r = resimulate(run)
    worst = max(r.max_leg_deviation, r.max_tension_deviation)
    ok = worst <= RESIM_TOLERANCE
    print(f"re-simulated {r.compared} ticks: largest deviation legs {r.max_leg_deviation:.3g}, "
          f"tension {r.max_tension_deviation:.3g} ({'ok' if ok else 'FAIL'}"
          f", tolerance {RESIM_TOLERANCE:g})")
    return 0 if ok else 1


def cell(value: object) -> object:
    """A CSV cell: numbers as numbers (``repr`` of floats round-trips), text neutralised
    against spreadsheet formula injection (a leading ``'``)."""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    text = str(value)
    return "'" + text if text.startswith(FORMULA_START) else text


def _write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[object]]) -> int:
    """A new CSV file, put in place whole (a full disk or a stop signal leaves none)."""
    n = 0

    def write(tmp: Path) -> None:
        nonlocal n
        with open(tmp, "x", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            for row in rows:
                w.writerow([cell(v) for v in row])
                n += 1

    outputs.write_new(path, write)
    return n


def export(args: argparse.Namespace) -> int:
    """CSV files: legs.csv, segments.csv, regime.csv (one time base: stamp_ns)."""
    run = load_run(args.run, args.namespace)
    _states(run, args.run)
    out: Path = args.csv
    paths = {name: out / f"{name}.csv" for name in ("legs", "segments", "regime")}
    taken = [str(p) for p in paths.values() if p.exists() or p.is_symlink()]
    if taken:  # checked for all three before anything is written
        raise BagError(f"{', '.join(taken)} exist(s); not overwriting")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, rows, what in (("legs", run.legs, ("position", "velocity", "friction")),
                             ("segments", run.segments, ("eps", "eps_rate", "tension"))):
        width = len(rows[0][1])
        header = ["stamp_ns", *(f"{q}_{i + 1}" for q in what for i in range(width))]
        n = _write_csv(paths[name], header, ([s, *a, *b, *c] for s, a, b, c in rows))
        written.append(f"{paths[name]} ({n} rows)")
    n = _write_csv(paths["regime"], ["stamp_ns", "regime"], run.regime)
    written.append(f"{paths['regime']} ({n} rows)")
    print("\n".join(written))
    return 0


def repair(args: argparse.Namespace) -> int:
    """Repair an interrupted bag (in place, originals kept; or into --output)."""
    progress: list[Progress] = []

    def on_progress(done: int, total: int) -> None:
        if not progress:  # on a terminal for bags of 64 MB or more, unless --progress
            progress.append(Progress(total, "repair", min_total=64 << 20, unit="bytes",
                                     enabled=args.progress))
        progress[0].update(done)

    try:
        lines = repair_bag(args.run, args.output, on_progress=on_progress)
        if progress:
            progress[0].update(progress[0].total)
    finally:
        if progress:
            progress[0].close()
    for line in lines:
        print(line)
    return 0
