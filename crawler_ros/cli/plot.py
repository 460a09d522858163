"""``crawler-ros plot RUN -o FIG.png``: the run in the style of the paper's figures.

RUN is a recorded bag, or a schedule file (YAML/JSON), which is simulated for the plot. One
time axis, the simulation's (state stamps; the regime takes the stamp of its tick).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from .. import outputs
from ..analysis import Run, load_run, run_of_scenario
from ..bag import BagError
from ..model import StasisDomain, load_scenario
from ..timebase import seconds
from .figure import DPI, FORMATS, dpi_arg

if TYPE_CHECKING:  # matplotlib is the plot extra, imported when a figure is drawn
    from matplotlib.axes import Axes

COLOURS = {"+": "#1f5fff", "-": "#e8331a", "0": "#bbbbbb"}


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``plot``."""
    p = sub.add_parser(
        "plot", help="plot a run or a schedule: legs, tension path in K, regime timeline",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Plot a recorded run, or a schedule file run through the exact solver, in\n"
                    "the style of the paper's figures: leg positions against simulated time,\n"
                    "the tension path in the stasis domain K (N = 2; for other N, each leg's\n"
                    "friction force against its bounds), and which leg slides when, on the\n"
                    "same time axis. Needs matplotlib (the plot extra). An existing figure is\n"
                    "never overwritten; a run without crawler states is an error, not an\n"
                    "empty plot.",
        epilog="examples:\n  crawler-ros plot runs/demo_20261214-101500 -o run.png\n"
               "  crawler-ros plot config/demo_schedule.yaml -o schedule.pdf --dpi 300\n"
               "  crawler-ros plot runs/two_crawlers --namespace /robot1 -o robot1.svg")
    p.add_argument("run", type=Path, help="bag directory or .mcap file, or a schedule file "
                                          "(.yaml, .yml, .json)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="FIG.png",
                   help="figure to write (the suffix picks the format: .png, .svg, .pdf)")
    p.add_argument("--namespace", default=None,
                   help="crawler namespace, e.g. /robot1 (default: the bag's only crawler)")
    p.add_argument("--force", action="store_true", help="replace an existing FIG")
    p.add_argument("--dpi", type=dpi_arg, default=DPI,
                   help=f"resolution of a .png (default {DPI}; 300 for print)")
    p.set_defaults(func=main)


SCHEDULE_SUFFIXES = (".yaml", ".yml", ".json")


def plot_run(run: Run, output: Path, title: str = "", marks: Sequence[tuple[int, str]] = (),
             dpi: int = DPI, force: bool = False) -> None:
    """Write a three-panel figure: legs vs time, tension path in K (N = 2; each leg's
    friction force against its bounds otherwise), regime. ``marks``: (stamp, label) of
    moments to show on the time axes (where the demo changes gait)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 7.5))
    grid = fig.add_gridspec(2, 2, width_ratios=[1.6, 1], height_ratios=[3, 1])
    ax_legs = fig.add_subplot(grid[0, 0])
    ax_k = fig.add_subplot(grid[:, 1])
    ax_reg = fig.add_subplot(grid[1, 0], sharex=ax_legs)
    t0 = run.start_ns  # one time base for every panel: the simulation's
    times = [seconds(s - t0) for s, *_ in run.legs]
    n1 = len(run.legs[0][1]) if run.legs else 0
    for j in range(n1):
        ax_legs.plot(times, [r[1][j] for r in run.legs], lw=1.4, label=f"leg {j + 1}")
    ax_legs.set_ylabel("leg position")
    ax_legs.set_title("legs")
    ax_legs.legend(loc="best", fontsize=8)
    ax_legs.grid(alpha=0.3)
    # regime timeline: one band per leg, coloured by slip
    if run.regime:
        legs = len(run.regime[0][1])
        for j in range(legs):
            for colour, spans in _spans(run.regime, j, t0).items():
                ax_reg.broken_barh(spans, (j + 0.7, 0.6), color=colour, lw=0)
        ax_reg.set_yticks(range(1, legs + 1))
        ax_reg.set_ylim(0.5, legs + 0.5)
        ax_reg.set_ylabel("leg")
    ax_reg.set_xlabel("time [s]")
    ax_reg.set_title("regime (blue: sliding forward, red: backward, grey: still)", fontsize=9)
    # the stasis domain and the tension path
    params = run.params
    if params.segments == 2 and all(len(r[3]) == 2 for r in run.segments[:1]):
        verts = StasisDomain(params).vertices()
        xs = [v[0] for v in verts] + [verts[0][0]]
        ys = [v[1] for v in verts] + [verts[0][1]]
        ax_k.fill(xs, ys, color="#e8331a", alpha=0.18, lw=0)
        ax_k.plot(xs, ys, color="#e8331a", lw=1.5, label="stasis domain K")
        ax_k.plot([r[3][0] for r in run.segments], [r[3][1] for r in run.segments],
                  color="#222222", lw=1.0, label="tension path")
        if run.segments:
            ax_k.plot(*run.segments[-1][3], "o", color="#222222")
        ax_k.axhline(0, color="#999999", lw=0.6)
        ax_k.axvline(0, color="#999999", lw=0.6)
        ax_k.set_xlabel("$T_1$")
        ax_k.set_ylabel("$T_2$")
        ax_k.set_aspect("equal", adjustable="datalim")
        ax_k.legend(loc="upper left", fontsize=8)
        ax_k.set_title("tension in the stasis domain")
    else:
        _bounds_panel(ax_k, run, times)
    for stamp, label in marks:
        x = seconds(stamp - t0)
        for ax in (ax_legs, ax_reg):
            ax.axvline(x, color="#555555", lw=0.9, ls=":")
        ax_legs.annotate(label, (x, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(3, -12), textcoords="offset points", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    outputs.write_new(output, lambda tmp: fig.savefig(tmp, dpi=dpi, format=tmp.suffix[1:]),
                      force)
    plt.close(fig)


def _spans(regime: list[tuple[int, str]], leg: int, t0: int
           ) -> dict[str, list[tuple[float, float]]]:
    """Leg ``leg``'s slip as (start, width) bars by colour: each regime code is the slip of
    the stretch (or tick) that ended at its stamp, so it fills the time since the last one;
    runs of one colour are merged."""
    out: dict[str, list[tuple[float, float]]] = {}
    prev = regime[0][0]
    for stamp, code in regime[1:]:
        colour = COLOURS.get(code[leg], "#000000") if leg < len(code) else "#000000"
        a, b = seconds(prev - t0), seconds(stamp - t0)
        bars = out.setdefault(colour, [])
        if bars and abs(bars[-1][0] + bars[-1][1] - a) <= 1e-12 * max(1.0, abs(a)):
            bars[-1] = (bars[-1][0], b - bars[-1][0])
        else:
            bars.append((a, b - a))
        prev = stamp
    return out


def _bounds_panel(ax: Axes, run: Run, times: list[float]) -> None:
    """N != 2: K is N-dimensional, so draw where the tension sits in it leg by leg: each
    friction force F_j over its bound (F-_j when pushed forward, F+_j when pulled back), so
    +1 is the backward face, -1 the forward face, and a leg slides only at +-1."""
    params = run.params
    fp, fm = params.friction_forward, params.friction_backward
    for j in range(params.legs):
        ratio = [f[j] / fm[j] if f[j] >= 0 else f[j] / fp[j] for _s, _x, _v, f in run.legs]
        ax.plot(times, ratio, lw=1.0, label=f"leg {j + 1}")
    for y in (-1.0, 1.0):
        ax.axhline(y, color="#e8331a", lw=1.2)
    ax.set_ylim(-1.15, 1.15)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("friction force / its bound")
    ax.set_title(f"where the tension sits in K (N = {params.segments}):\n"
                 "+1 backward face, -1 forward face", fontsize=9)
    ax.legend(loc="lower right", fontsize=7, ncol=2)
    ax.grid(alpha=0.3)


def main(args: argparse.Namespace) -> int:
    """Entry point of ``crawler-ros plot``."""
    outputs.check(args.output, FORMATS, args.force, "figure")
    if args.run.suffix.lower() in SCHEDULE_SUFFIXES and not args.run.is_dir():
        run = run_of_scenario(load_scenario(args.run))
    else:
        run = load_run(args.run, args.namespace)
    if not run.legs:
        raise BagError(f"{args.run}: no state/legs messages of the crawler "
                       f"{run.namespace or '/'}; nothing to plot")
    plot_run(run, args.output, title=str(args.run), dpi=args.dpi, force=args.force)
    print(f"wrote {args.output}")
    return 0
