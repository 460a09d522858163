"""``crawler-ros sweep SPEC --out DIR``: exact parameter sweeps and the motility atlas."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .. import stopping
from .progress import Progress, add_option

if TYPE_CHECKING:
    from ..sweep.store import SweepDir

#: The most points the maps are drawn for: drawing reads the whole results table and makes
#: arrays per point (measured: 2.1 GB peak, 39 s, for 5,000,000 points of the paper atlas's
#: columns; linear in the points). Larger sweeps are refused up front unless --no-atlas.
MAX_ATLAS_POINTS = 5_000_000
ATLAS_BYTES_PER_POINT = 434


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``sweep`` sub-command."""
    from ..sweep.atlas import DPI as ATLAS_DPI
    from ..sweep.execute import CONNECT_SECONDS
    from ..sweep.store import CHECKPOINT_SECONDS
    from .figure import dpi_arg

    p = sub.add_parser(
        "sweep", help="sweep parameters through the exact solver; results.parquet + atlas.png",
        description="Run every point of a SPEC (YAML: crawler, gait, periods, vary[, random])\n"
                    "to its periodic regime: locally on every core by default, or on a Dask\n"
                    "cluster. The same SPEC and DIR resume an interrupted sweep (Ctrl-C,\n"
                    "SIGTERM, SIGHUP, a kill or a power cut: the chunks stored are kept).",
        epilog="examples:\n"
               "  crawler-ros sweep config/sweeps/paper.yaml --out runs/paper\n"
               "  crawler-ros sweep config/sweeps/paper.yaml --out runs/paper "
               "--column periods_to_periodic --atlas settling.png\n"
               "  crawler-ros sweep config/sweeps/paper.yaml --out runs/paper "
               "--scheduler tcp://127.0.0.1:8786\n\n"
               "SPEC format, results columns and running on a cluster: docs/atlas.md",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", type=Path, help="sweep SPEC (YAML)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output directory (new, or the one of an interrupted run of this SPEC)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default and most: one per core this process "
                        "may use, fewer if memory is short)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://127.0.0.1:8786 "
                        "(tls:// with Dask's TLS settings)")
    p.add_argument("--connect-timeout", type=float, default=CONNECT_SECONDS, metavar="SECONDS",
                   help="how long connecting to --scheduler may take in all (default: "
                        f"{CONNECT_SECONDS:g})")
    p.add_argument("--checkpoint", type=float, default=CHECKPOINT_SECONDS, metavar="SECONDS",
                   help="how long from the start finished chunks stay in memory only; after "
                        "it they are stored when the next chunk is done (what a kill may lose: "
                        "this and a chunk; a stop signal or a failure stores them; default: "
                        f"{CHECKPOINT_SECONDS:g}; 0 stores each chunk when done)")
    p.add_argument("--column", default="displacement_per_period", metavar="NAME",
                   help="the result column atlas.png maps (default: displacement_per_period)")
    p.add_argument("--atlas", type=Path, default=None, metavar="FIG.png",
                   help="where to draw the maps, by the name given, whose suffix picks the "
                        "format (.png, .pdf or .svg; default: DIR/atlas.png)")
    p.add_argument("--dpi", type=dpi_arg, default=ATLAS_DPI,
                   help=f"the maps' resolution, for a raster format (default: {ATLAS_DPI}; "
                        "300 for print)")
    p.add_argument("--no-atlas", action="store_true", help="do not draw the maps")
    p.add_argument("--force", action="store_true",
                   help="let the maps replace an existing file (a symlink there is replaced "
                        "itself, never followed)")
    add_option(p)
    p.set_defaults(func=run)


def check_atlas(path: Path, force: bool) -> None:
    """Refuse the maps' file up front (before any point is computed), in one line: a name
    without a figure suffix (used as given, never completed), a directory, a missing
    directory, an existing file without ``force``; or no matplotlib."""
    import importlib.util

    from .. import outputs
    from ..sweep import SpecError
    from .figure import FORMATS

    if importlib.util.find_spec("matplotlib") is None:
        raise SpecError("--atlas", "needs matplotlib: pip install 'crawler_ros[plot]' "
                                   "(or --no-atlas)")
    try:
        outputs.check(path, FORMATS, force, "figure")
    except outputs.OutputError as e:
        raise SpecError("--atlas", str(e)) from None


def _store_held(out: SweepDir) -> None:
    """Store the chunks held in memory, unless a second stop signal says not to wait."""
    try:
        out.keep_held()
    except KeyboardInterrupt:
        pass


def run(args: argparse.Namespace) -> int:
    """Entry point of ``crawler-ros sweep``: SIGTERM and SIGHUP act as Ctrl-C throughout
    (before the points are computed, main's one line; while, the sweep's own)."""
    with stopping.installed():  # (main installs them already; run() may be called alone)
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from .. import outputs
    from ..sweep import SpecError, SweepDir, load_sweep, run_sweep
    from ..sweep.compute import RESULT_COLUMNS
    from ..sweep.execute import check_workers, connect, connect_seconds
    from ..sweep.store import checkpoint_seconds

    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise SpecError("sweep", "needs pyarrow: pip install 'crawler_ros[sweep]'") from None
    if args.scheduler is not None and args.workers is not None:
        raise SpecError("--workers", "the cluster's workers do the work with --scheduler")
    if args.workers is not None:
        check_workers(args.workers)
    connect_seconds(args.connect_timeout)
    checkpoint_seconds(args.checkpoint)
    sweep, text = load_sweep(args.spec)
    if args.column not in ("displacement_per_stroke", *RESULT_COLUMNS):
        raise SpecError("--column", f"unknown column {args.column!r}")
    if not args.no_atlas and sweep.total > MAX_ATLAS_POINTS:
        need = sweep.total * ATLAS_BYTES_PER_POINT / 2**30
        raise SpecError("--atlas", f"the maps of {sweep.total:,} points would take about "
                                   f"{need:.0f} GB of memory; they are drawn for at most "
                                   f"{MAX_ATLAS_POINTS:,}: pass --no-atlas (the results are "
                                   f"all there), or map a coarser SPEC")
    if args.atlas is not None and not args.no_atlas:  # refused before any work is done
        check_atlas(args.atlas, args.force)
    # before DIR is touched
    client = connect(args.scheduler, args.connect_timeout) if args.scheduler else None
    try:
        out = SweepDir(args.out, sweep, text, args.checkpoint)
    except BaseException:
        if client is not None:
            client.close()
        raise
    atlas = args.atlas or out.path / "atlas.png"
    count = [0]
    doing = "computing"
    try:
        if not args.no_atlas:
            check_atlas(atlas, args.force)
        progress = None
        try:
            if out.complete():
                count[0] = sweep.total
                print(f"sweep: {out.results} is complete ({sweep.total} points)",
                      file=sys.stderr)
            else:
                stored = out.done_chunks()
                count[0] = sum(len(sweep.chunk_range(k)) for k in stored)
                if count[0]:
                    print(f"sweep: resuming, {count[0]} of {sweep.total} points already "
                          f"done", file=sys.stderr)
                progress = Progress(sweep.total, "sweep", min_total=1, unit="points",
                                    enabled=args.progress, start=count[0])
                progress.update(count[0])

                def on_chunk(points: int) -> None:
                    count[0] += points
                    assert progress is not None
                    progress.update(count[0])

                run_sweep(out, args.workers, client, on_chunk, stored=stored)
                progress.close()
                progress = None
                doing = "merging"
                out.merge()
            if not args.no_atlas:
                doing = "drawing"
                from ..sweep.atlas import draw_atlas

                try:
                    outputs.write_new(atlas, lambda tmp: draw_atlas(
                        sweep, out.results, tmp, args.column, args.dpi), args.force)
                except outputs.OutputError as e:
                    raise SpecError("--atlas", str(e)) from None
        except KeyboardInterrupt as e:  # Ctrl-C, SIGTERM, SIGHUP: say how to go on
            if progress is not None:
                progress.close()
            if doing == "drawing":
                then = f"the results are complete; the maps were not drawn ({atlas})"
            else:
                _store_held(out)
                count[0] -= out.held_points  # the chunks a second signal kept from the disk
                then = (f"{count[0]:,} of {sweep.total:,} points are stored in {out.path}"
                        + (" (not yet merged)" if doing == "merging" else ""))
            print(f"crawler-ros: sweep interrupted ({stopping.signal_name(e)}) while {doing}: "
                  f"{then}; run the same command again to resume", file=sys.stderr)
            return stopping.exit_status(e)
    finally:
        out.close()
        if client is not None:
            client.close()
    print(f"{sweep.total} points -> {out.results}"
          f"{'' if args.no_atlas else f', {atlas}'}")
    return 0
