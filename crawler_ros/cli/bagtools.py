"""``crawler-ros info | resim | export | repair``: offline tools on recorded runs."""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from ..analysis import load_run, resimulate
from ..bag import BagReader, repair_bag

RESIM_TOLERANCE = 1e-9


def add_parsers(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register the bag sub-commands."""
    p = sub.add_parser("info", help="topics, types, counts, duration, compression of a run")
    p.add_argument("run", type=Path, help="bag directory or .mcap file")
    p.set_defaults(func=info)
    p = sub.add_parser("resim", help="re-simulate a run from its recorded rates; compare")
    p.add_argument("run", type=Path)
    p.add_argument("--namespace", default="", help="crawler namespace, e.g. /robot1")
    p.set_defaults(func=resim)
    p = sub.add_parser("export", help="write the crawler topics of a run as CSV files")
    p.add_argument("run", type=Path)
    p.add_argument("--csv", type=Path, required=True, metavar="DIR")
    p.add_argument("--namespace", default="")
    p.set_defaults(func=export)
    p = sub.add_parser("repair", help="make an interrupted recording a complete bag again")
    p.add_argument("run", type=Path, help="bag directory")
    p.set_defaults(func=repair)


def info(args: argparse.Namespace) -> int:
    """Print what a bag holds."""
    reader = BagReader(args.run)
    topics = reader.topics()
    start, end = reader.start_ns or 0, reader.end_ns or 0
    print(f"bag:          {args.run}")
    print(f"files:        {', '.join(f.name for f in reader.files)}")
    print(f"duration:     {(end - start) * 1e-9:.3f} s")
    print(f"messages:     {sum(t.count for t in topics.values())}")
    print(f"compression:  {', '.join(sorted(reader.compression)) or 'none'}")
    width = max((len(t) for t in topics), default=5)
    print("topics:")
    for name, t in sorted(topics.items()):
        print(f"  {name:<{width}}  {t.count:>8}  {t.type}")
    return 0


def resim(args: argparse.Namespace) -> int:
    """Re-simulate and report the largest deviation; non-zero exit above 1e-9."""
    run = load_run(args.run, args.namespace)
    try:
        r = resimulate(run)
    except ValueError as e:
        print(f"crawler-ros: error: {args.run}: {e}", file=sys.stderr)
        return 2
    worst = max(r.max_leg_deviation, r.max_tension_deviation)
    print(f"re-simulated {r.compared} ticks: largest deviation legs {r.max_leg_deviation:.3g}, "
          f"tension {r.max_tension_deviation:.3g} ({'ok' if worst <= RESIM_TOLERANCE else 'FAIL'}"
          f", tolerance {RESIM_TOLERANCE:g})")
    return 0 if worst <= RESIM_TOLERANCE else 1


def export(args: argparse.Namespace) -> int:
    """CSV files: legs.csv, segments.csv, regime.csv."""
    run = load_run(args.run, args.namespace)
    out: Path = args.csv
    out.mkdir(parents=True, exist_ok=True)
    n = len(run.legs[0][1]) if run.legs else 0
    m = len(run.segments[0][1]) if run.segments else 0
    written = []
    for name, rows, width, what in (("legs", run.legs, n, ("position", "velocity", "friction")),
                                    ("segments", run.segments, m,
                                     ("eps", "eps_rate", "tension"))):
        path = out / f"{name}.csv"
        if path.exists():
            print(f"crawler-ros: error: {path} exists; not overwriting it", file=sys.stderr)
            return 2
        with open(path, "x", newline="") as f:
            w = csv.writer(f)
            w.writerow(["stamp_ns", *(f"{q}_{i + 1}" for q in what for i in range(width))])
            for stamp, a, b, c in rows:
                w.writerow([stamp, *map(repr, a), *map(repr, b), *map(repr, c)])
        written.append(f"{path} ({len(rows)} rows)")
    path = out / "regime.csv"
    with open(path, "x", newline="") as f:
        w = csv.writer(f)
        w.writerow(["log_time_ns", "regime"])
        w.writerows(run.regime)
    written.append(f"{path} ({len(run.regime)} rows)")
    print("\n".join(written))
    return 0


def repair(args: argparse.Namespace) -> int:
    """Repair an interrupted bag in place (originals kept)."""
    for line in repair_bag(args.run):
        print(line)
    return 0
