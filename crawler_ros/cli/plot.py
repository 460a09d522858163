"""``crawler-ros plot RUN -o FIG.png``: the run in the style of the paper's figures.

One time axis, the simulation's (state stamps; the regime takes the stamp of its tick).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..analysis import Run, load_run
from ..bag import BagError
from ..model import StasisDomain
from ..timebase import seconds

COLOURS = {"+": "#1f5fff", "-": "#e8331a", "0": "#bbbbbb"}


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``plot``."""
    p = sub.add_parser(
        "plot", help="plot a run: legs, tension path in K, regime timeline",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Plot a recorded run in the style of the paper's figures: leg positions\n"
                    "against simulated time, the tension path in the stasis domain K of the\n"
                    "recorded crawler (N = 2), and which leg slides when, on the same time\n"
                    "axis. Needs matplotlib (the plot extra). An existing figure is never\n"
                    "overwritten; a run without crawler states is an error, not an empty plot.",
        epilog="examples:\n  crawler-ros plot runs/demo_20261214-101500 -o run.png\n"
               "  crawler-ros plot runs/two_crawlers --namespace /robot1 -o robot1.png")
    p.add_argument("run", type=Path, help="bag directory or .mcap file")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="FIG.png",
                   help="figure to write (the suffix picks the format: .png, .svg, .pdf)")
    p.add_argument("--namespace", default=None,
                   help="crawler namespace, e.g. /robot1 (default: the bag's only crawler)")
    p.set_defaults(func=main)


def plot_run(run: Run, output: Path, title: str = "") -> None:
    """Write a three-panel figure: legs vs time, tension path in K (N = 2), regime."""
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
        for j in range(len(run.regime[0][1])):
            xs = [seconds(t - t0) for t, _ in run.regime]
            cs = [COLOURS.get(code[j], "#000000") if j < len(code) else "#000000"
                  for _t, code in run.regime]
            ax_reg.scatter(xs, [j + 1] * len(xs), c=cs, marker="|", s=120, linewidths=1.5)
        ax_reg.set_yticks(range(1, len(run.regime[0][1]) + 1))
        ax_reg.set_ylabel("leg")
    ax_reg.set_xlabel("time [s]")
    ax_reg.set_title("regime (blue: sliding forward, red: backward, grey: still)", fontsize=9)
    # the stasis domain and the tension path
    params = run.params
    if params.segments == 2:
        verts = StasisDomain(params).vertices()
        xs = [v[0] for v in verts] + [verts[0][0]]
        ys = [v[1] for v in verts] + [verts[0][1]]
        ax_k.fill(xs, ys, color="#e8331a", alpha=0.18, lw=0)
        ax_k.plot(xs, ys, color="#e8331a", lw=1.5, label="stasis domain K")
        ax_k.plot([r[3][0] for r in run.segments], [r[3][1] for r in run.segments],
                  color="#222222", lw=1.0, ls="--", label="tension path")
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
        ax_k.axis("off")
        ax_k.text(0.5, 0.5, f"N = {params.segments}: K is {params.segments}-dimensional",
                  ha="center", transform=ax_k.transAxes)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(output, dpi=110)
    plt.close(fig)


def main(args: argparse.Namespace) -> int:
    """Entry point of ``crawler-ros plot``."""
    if args.output.exists() or args.output.is_symlink():
        raise BagError(f"{args.output} exists; not overwriting it")
    run = load_run(args.run, args.namespace)
    if not run.legs:
        raise BagError(f"{args.run}: no state/legs messages of the crawler "
                       f"{run.namespace or '/'}; nothing to plot")
    plot_run(run, args.output, title=str(args.run))
    print(f"wrote {args.output}")
    return 0
