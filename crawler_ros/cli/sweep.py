"""``crawler-ros sweep SPEC --out DIR``: exact parameter sweeps and the motility atlas."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .progress import Progress


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register the ``sweep`` sub-command."""
    p = sub.add_parser(
        "sweep", help="sweep parameters through the exact solver; results.parquet + atlas.png",
        description="Run every point of a SPEC (YAML: crawler, gait, periods, vary[, random])\n"
                    "to its periodic regime: locally on every core by default, or on a Dask\n"
                    "cluster. The same SPEC and DIR resume an interrupted sweep.",
        epilog="examples:\n"
               "  crawler-ros sweep config/sweeps/paper.yaml --out runs/paper\n"
               "  crawler-ros sweep config/sweeps/paper.yaml --out runs/paper "
               "--column periods_to_periodic --atlas settling.png\n"
               "  crawler-ros sweep config/sweeps/paper.yaml --out runs/paper "
               "--scheduler tcp://127.0.0.1:8786\n\n"
               "SPEC format and results columns: docs/atlas.md",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", type=Path, help="sweep SPEC (YAML)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output directory (new, or the one of an interrupted run of this SPEC)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: every core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--column", default="displacement_per_period", metavar="NAME",
                   help="the result column atlas.png maps (default: displacement_per_period)")
    p.add_argument("--atlas", type=Path, default=None, metavar="FIG.png",
                   help="where to draw the maps (default: DIR/atlas.png)")
    p.add_argument("--no-atlas", action="store_true", help="do not draw the maps")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``crawler-ros sweep``."""
    from ..sweep import SpecError, SweepDir, load_sweep, run_sweep
    from ..sweep.compute import RESULT_COLUMNS
    from ..sweep.execute import connect

    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise SpecError("sweep", "needs pyarrow: pip install 'crawler_ros[sweep]'") from None
    if args.workers is not None and args.workers < 1:
        raise SpecError("--workers", f"must be >= 1, got {args.workers}")
    if args.scheduler is not None and args.workers is not None:
        raise SpecError("--workers", "the cluster's workers do the work with --scheduler")
    sweep, text = load_sweep(args.spec)
    if args.column not in ("displacement_per_stroke", *RESULT_COLUMNS):
        raise SpecError("--column", f"unknown column {args.column!r}")
    client = connect(args.scheduler) if args.scheduler else None  # before DIR is touched
    try:
        out = SweepDir(args.out, sweep, text)
    except BaseException:
        if client is not None:
            client.close()
        raise
    try:
        if out.results.exists():
            print(f"sweep: {out.results} is complete ({sweep.total} points)", file=sys.stderr)
        else:
            done = sum(len(sweep.chunk_range(k)) for k in out.done_chunks())
            if done:
                print(f"sweep: resuming, {done} of {sweep.total} points already done",
                      file=sys.stderr)
            progress = Progress(sweep.total, "sweep", min_total=1)
            count = [done]

            def on_chunk(points: int) -> None:
                count[0] += points
                progress.update(count[0])

            try:
                run_sweep(out, args.workers, client, on_chunk)
            finally:
                progress.close()
            out.merge()
        atlas = args.atlas or out.path / "atlas.png"
        if not args.no_atlas:
            from ..sweep.atlas import draw_atlas

            draw_atlas(sweep, out.results, atlas, args.column)
    finally:
        out.close()
        if client is not None:
            client.close()
    print(f"{sweep.total} points -> {out.results}"
          f"{'' if args.no_atlas else f', {atlas}'}")
    return 0
