"""``crawler-ros demo``: simulator, gait and recorder together, then a plot and a summary.

All three nodes run in this one process on one executor: the simulator in ``lockstep``
(as fast as possible unless ``--real-time``), the gait answering every ``/clock`` tick, the
recorder writing everything to a bag. Then the bag is read back, re-simulated, plotted.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import textwrap
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import yaml

from .. import outputs, stopping, timebase
from ..model import CrawlerParams, ModelError, Step, closed_forms
from ..model.strategies import GAITS, gait_phases, gait_steps
from ..ros_env import Domain, environment_problem, localhost_only
from ..timebase import to_ns
from .figure import DPI, dpi_arg

if TYPE_CHECKING:  # the ros extra, imported when the demo runs
    from rclpy.executors import Executor

    from ..nodes.foxglove_node import LiveBridge

#: The topics the recorder must have subscribed to before the demo starts moving.
RECORDED = ("state/legs", "state/segments", "state/regime", "state/events", "state/model",
            "state/centroid", "/clock", "actuation/eps_rate", "gait/phase")

T = TypeVar("T")
ALL_GAITS = (*GAITS, "lean")
#: Bounds that keep a demo a demo (a larger run: crawler-ros simulate, or the nodes).
MAX_SEGMENTS, MAX_PERIODS = 64, 1000
TAU = 0.5  # s per phase: a multiple of the simulator's 10 ms tick


def default_gaits(segments: int) -> str:
    """Gaits that move a crawler of ``segments`` segments with the demo's friction (F- = 1.5)."""
    if segments == 2:
        return "backward,forward"  # the paper's two strategies, one after the other
    return "sawtooth" if segments == 1 else "lean"  # lean backward needs F- < N F+


def gait_segments(gait: str) -> int | None:
    """The one N a gait is defined for, or None if it takes any N."""
    def takes(n: int) -> bool:
        try:
            gait_phases(gait, n)
        except ModelError:
            return False
        return True

    if takes(1) and takes(3):
        return None
    return next(n for n in range(1, 9) if takes(n))


def _gait_help() -> str:
    fixed: dict[int, list[str]] = {}
    anyn: list[str] = []
    for g in ALL_GAITS:
        n = gait_segments(g)
        (anyn if n is None else fixed.setdefault(n, [])).append(g)
    parts = [f"N = {n}: {', '.join(gs)}" for n, gs in sorted(fixed.items())]
    return "; ".join([*parts, f"any N: {', '.join(anyn)}"])


EPILOG = f"""\
{textwrap.fill(f"gaits by number of segments: {_gait_help()}.", 88)}
default gaits: backward,forward for N = 2, lean for N >= 3, sawtooth for N = 1.

examples:
  crawler-ros demo
  crawler-ros demo --segments 5                   lean, one leg back at a time
  crawler-ros demo --gait both_ways --amplitude 8
  crawler-ros demo --output runs/mine --real-time

Writes the bag OUTPUT/, the plot OUTPUT.png and the gait played OUTPUT.gait.yaml; none of
them is replaced unless --force is given. Needs the ros and plot extras.
"""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``demo``."""
    p = sub.add_parser(
        "demo", help="run simulator + gait + recorder; write a bag and a plot",
        description="Run crawler_sim (lock-step), crawler_gait and crawler_recorder together\n"
                    "in this process, then read the bag back, re-simulate it, plot it, and\n"
                    "compare the displacement per period with the closed forms.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gait", default=None,
                   help="a gait, or several separated by commas, played one after the other "
                        "(default: backward,forward for N = 2, lean otherwise; see below)")
    p.add_argument("--amplitude", type=float, default=6.0,
                   help="eta*tau, the change of eps per phase (default 6)")
    p.add_argument("--periods", type=int, default=4, help="periods of each gait (default 4)")
    p.add_argument("--segments", type=int, default=2, metavar="N",
                   help=f"number of segments, 1 to {MAX_SEGMENTS} (default 2)")
    p.add_argument("--friction-backward", type=float, default=1.5, metavar="F_MINUS",
                   help="F-, with F+ = 1 (default 1.5)")
    p.add_argument("--output", type=Path, default=None,
                   help="bag directory (default: a new runs/demo_<timestamp>)")
    p.add_argument("--force", action="store_true",
                   help="replace an existing OUTPUT bag, OUTPUT.png and OUTPUT.gait.yaml")
    p.add_argument("--figure-format", choices=("png", "pdf", "svg"), default="png",
                   help="the plot's format (default png; pdf or svg for publication)")
    p.add_argument("--dpi", type=dpi_arg, default=DPI,
                   help=f"the plot's resolution if png (default {DPI}; 300 for print)")
    p.add_argument("--real-time", action="store_true",
                   help="run at real time instead of as fast as possible")
    p.add_argument("--live", action="store_true",
                   help="also serve the run to Foxglove (crawler_foxglove on 127.0.0.1, "
                        "printing the address to open); implies --real-time")
    p.add_argument("--port", type=int, default=8765,
                   help="--live: the WebSocket port on 127.0.0.1 (default 8765)")
    p.add_argument("--view", action="store_true",
                   help="also stream the run to Rerun's web viewer on 127.0.0.1 (printing the "
                        "address; it serves the run until Ctrl-C); implies --real-time")
    p.add_argument("--view-port", type=int, default=9090,
                   help="--view: the viewer's port on 127.0.0.1 (default 9090; 0: any free)")
    p.set_defaults(func=run)


def _beside(output: Path, suffix: str) -> Path:
    """``runs/x`` -> ``runs/x.png`` (a dot in the name stays: ``runs/x.1.png``)."""
    return output.parent / (output.name + suffix)


def _outputs(output: Path, figure: str = "png") -> list[Path]:
    return [output, _beside(output, f".{figure}"), _beside(output, ".gait.yaml")]


def _is_a_bag(path: Path) -> bool:
    """Only a directory of .mcap files and metadata.yaml may be replaced by --force."""
    if path.is_symlink() or not path.is_dir():
        return False
    entries = list(path.iterdir())
    return bool(entries) and all(
        p.is_file() and not p.is_symlink()
        and (p.name == "metadata.yaml" or p.suffix in (".mcap", ".broken")) for p in entries)


def _clear_outputs(output: Path, force: bool, figure: str = "png") -> None:
    """Refuse existing outputs, or (``--force``) remove them and say so."""
    existing = [p for p in _outputs(output, figure) if p.exists() or p.is_symlink()]
    if not existing:
        return
    names = ", ".join(str(p) for p in existing)
    if not force:
        one = len(existing) == 1
        raise ModelError("output", f"{names} {'exists' if one else 'exist'}; nothing is ever "
                                   f"overwritten (--force replaces {'it' if one else 'them'})")
    for p in existing:
        if p == output and not _is_a_bag(p):
            raise ModelError("output", f"{p} exists and is not a bag (only .mcap files and "
                                       "metadata.yaml); not replacing it even with --force")
        if p != output and p.is_dir() and not p.is_symlink():
            raise ModelError("output", f"{p} is a directory; not replacing it")
    print(f"crawler-ros demo: --force: replacing {names}", file=sys.stderr)
    for p in existing:
        if p == output:
            shutil.rmtree(p)
        else:
            p.unlink()


def _check(args: argparse.Namespace) -> list[str]:
    """Validate every option before anything is written; the gaits to play."""
    n = args.segments
    if not 1 <= n <= MAX_SEGMENTS:
        raise ModelError("--segments", f"expected 1 to {MAX_SEGMENTS}, got {n}")
    if not 1 <= args.periods <= MAX_PERIODS:
        raise ModelError("--periods", f"expected 1 to {MAX_PERIODS}, got {args.periods}")
    if not (math.isfinite(args.amplitude) and args.amplitude > 0):
        raise ModelError("--amplitude", f"expected a finite number > 0, got {args.amplitude}")
    CrawlerParams([1.0] * n, [1.0] * n, 1.0, args.friction_backward)  # names a bad F-
    spec = args.gait if args.gait is not None else default_gaits(n)
    gaits = [g.strip() for g in spec.split(",") if g.strip()]
    if not gaits:
        raise ModelError("--gait", "no gait given")
    for g in gaits:
        if g not in ALL_GAITS:
            raise ModelError("--gait", f"unknown gait {g!r}; known: {', '.join(ALL_GAITS)}")
        want = gait_segments(g)
        if want is not None and want != n:
            raise ModelError("--gait", f"{g!r} is defined for {want} segments, not {n} "
                                       f"(for N = {n}: {default_gaits(n)}; see --help)")
    return gaits


def _node_classes() -> tuple[type, type, type]:
    """The three nodes (imported before anything is written: a broken install fails first)."""
    from ..nodes.gait_node import CrawlerGaitNode
    from ..nodes.recorder_node import CrawlerRecorderNode
    from ..nodes.sim_node import CrawlerSimNode

    return CrawlerGaitNode, CrawlerRecorderNode, CrawlerSimNode


def run(args: argparse.Namespace) -> int:
    """Entry point of ``crawler-ros demo``."""
    if args.live:
        from .main import require

        require("demo --live", "live")
        if not 1 <= args.port <= 65535:
            raise ModelError("--port", f"must be 1 to 65535, got {args.port}")
        args.real_time = True  # a run to watch: as fast as possible would be over at once
    if args.view:
        from .main import require

        require("demo --view", "view")
        if not 0 <= args.view_port <= 65535:
            raise ModelError("--view-port", f"must be 0 to 65535, got {args.view_port}")
        args.real_time = True
    gaits = _check(args)
    localhost_only()
    problem = environment_problem()
    if problem is not None:
        raise ModelError("ROS environment", problem)
    _node_classes()
    n = args.segments
    phases = [s for g in gaits for s in gait_steps(g, args.amplitude, TAU, n) * args.periods]
    from ..bag import new_bag_path

    output: Path = args.output or new_bag_path("runs", "demo")
    _clear_outputs(output, args.force, args.figure_format)
    made = Made(output, args.figure_format)
    try:
        return _run(args, gaits, phases, output, made)
    except KeyboardInterrupt as e:  # a stop signal outside the run's own loops
        signum = stopping.signal_of(e)
        print(made.interrupted(signum), file=sys.stderr)
        return stopping.exit_status(signum)
    except BaseException:
        made.discard()  # a failed demo leaves nothing half-made
        raise


class Made:
    """What this demo has written so far, to be discarded if it fails: the gait file, the
    bag (once the recorder may have begun it) and the plot (put in place whole)."""

    def __init__(self, output: Path, figure: str) -> None:
        self.output = output
        self.gait = _beside(output, ".gait.yaml")
        self.figure = _beside(output, f".{figure}")
        self.paths: list[Path] = []
        self.states = 0  # crawler states in the finished bag
        self.reached = 0.0  # the simulation time the run reached

    def discard(self) -> list[Path]:
        """Remove what was made; the paths removed."""
        gone = []
        for path in reversed(self.paths):
            try:
                if path.is_dir() and not path.is_symlink():
                    shutil.rmtree(path)
                else:
                    path.unlink()
            except FileNotFoundError:
                continue
            gone.append(path)
        self.paths.clear()
        return gone

    def interrupted(self, signum: int) -> str:
        """Keep a finished bag of a run that had begun (and the gait file beside it), discard
        the rest; the one line that says what is left."""
        what = f"crawler-ros demo: interrupted ({stopping.signal_name(signum)})"
        if self.states and self.output in self.paths:
            plot = f", the plot {self.figure}" if self.figure.exists() else "; no plot"
            return (f"{what} at t = {self.reached:.6g} s of the run: kept {self.output} (a "
                    f"finished, readable bag of the run up to there, {self.states} states) "
                    f"and {self.gait}{plot}")
        gone = self.discard()
        removed = f" (removed {', '.join(map(str, gone))})" if gone else ""
        return f"{what} before the run began: nothing kept{removed}"


def _run(args: argparse.Namespace, gaits: list[str], phases: list[Step], output: Path,
         made: Made) -> int:
    output.parent.mkdir(parents=True, exist_ok=True)
    text = yaml.safe_dump([{"duration": s.duration, "eps_rate": list(s.eps_rate)}
                           for s in phases])
    made.paths.append(made.gait)
    def write_gait(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    _writing(made.gait, lambda: outputs.write_new(made.gait, write_gait))
    domain = None
    if not os.environ.get("ROS_DOMAIN_ID", "").strip():
        domain = Domain()
        os.environ["ROS_DOMAIN_ID"] = str(domain.id)
    viewer = _viewer(args, args.segments, output) if args.view else None
    try:
        t0 = time.monotonic()
        made.paths.append(output)  # from here on the recorder may have begun the bag
        try:
            played = _play(args, args.segments, made.gait, output,
                           sum(s.duration for s in phases), viewer)
        finally:
            if domain is not None:
                domain.close()
        made.states, made.reached = played.states, played.reached
        if played.failure is not None:  # a full disk: half a bag is no result
            e = played.failure
            gone = ", ".join(map(str, made.discard()))
            raise OSError(e.errno, f"{e.strerror or e} (the recorder could not write the bag; "
                                   f"removed {gone})", str(output))
        if played.signal is not None:
            print(made.interrupted(played.signal), file=sys.stderr)
            return stopping.exit_status(played.signal)
        elapsed = time.monotonic() - t0
        made.paths.append(made.figure)
        try:
            code = _writing(made.figure, lambda: _report(args, gaits, output, TAU, elapsed))
        except OSError as e:  # a full disk: the bag is whole, only the plot is missing
            made.paths = [made.figure]
            raise OSError(e.errno, f"{e.strerror or e}; kept the complete bag {output} and "
                                   f"{made.gait}, no plot", e.filename) from None
        made.paths.clear()  # all made: nothing to discard any more
        if viewer is not None:
            from ..view.server import serve_until_stopped

            print(f"viewer: still serving the run at {viewer.url} (Ctrl-C stops)", flush=True)
            print(f"crawler-ros demo: viewer {serve_until_stopped(viewer.server)}",
                  file=sys.stderr)
        return code
    finally:
        if viewer is not None:
            viewer.close()


def _writing(path: Path, write: Callable[[], T]) -> T:
    """``write()``; an OSError without a file name (a full disk on write or close) names
    ``path``."""
    try:
        return write()
    except OSError as e:
        where = "" if e.filename is None else str(e.filename)
        if not where or Path(where).parent.name.startswith(f".{path.name[:100]}."):
            raise OSError(e.errno, e.strerror or str(e), str(path)) from None  # our temp file
        raise


def _viewer(args: argparse.Namespace, n: int, output: Path) -> Any:
    """--view: the browser viewer the run streams to (crawler_ros.nodes.view_bridge)."""
    from ..nodes.view_bridge import LiveViewer

    viewer = LiveViewer(args.view_port, CrawlerParams([1.0] * n, [1.0] * n, 1.0,
                                                      args.friction_backward), output.name)
    print(f"viewer: {viewer.url} (Rerun; the run streams to it)", flush=True)
    return viewer


@dataclass
class Played:
    """How the run went: crawler states in the finished bag, the simulation time reached,
    the recorder's write error if it had one, the stop signal that cut the run short."""

    states: int = 0
    reached: float = 0.0
    failure: OSError | None = None
    signal: int | None = None


def _play(args: argparse.Namespace, n: int, gait_file: Path, output: Path,
          duration_s: float, viewer: Any = None) -> Played:
    """The three nodes on one executor. Stop signals are only noted from rclpy's init on
    (the spin loops end at the next callback boundary, never inside a bag write), so that
    the nodes are torn down whole and the bag is closed, readable."""
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from ..nodes.runner import destroy

    CrawlerGaitNode, CrawlerRecorderNode, CrawlerSimNode = _node_classes()  # noqa: N806
    model = [Parameter("stiffness", value=[1.0] * n), Parameter("rest_length", value=[1.0] * n),
             Parameter("friction_forward", value=[1.0]),
             Parameter("friction_backward", value=[args.friction_backward])]
    sim_time = Parameter("use_sim_time", value=True)
    played = Played()
    nodes: list[Any] = []
    recorder = sim = gait = None
    with stopping.deferred():
        rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
        try:
            if stopping.requested() is None:  # never begin a bag that is being stopped
                recorder = CrawlerRecorderNode(parameter_overrides=[
                    Parameter("output", value=str(output)), sim_time])
                nodes.append(recorder)

            def going() -> bool:  # neither a stop signal nor a recorder that cannot write
                return (stopping.requested() is None and recorder is not None
                        and not recorder.failed)

            if going():
                sim = CrawlerSimNode(parameter_overrides=[
                    Parameter("clock_mode", value="lockstep"), Parameter("rate", value=100.0),
                    Parameter("real_time_factor", value=1.0 if args.real_time else 0.0),
                    Parameter("command_timeout", value=0.0),
                    Parameter("lockstep_timeout", value=5.0),
                    Parameter("start_paused", value=True), *model])
                nodes.append(sim)
            if going():
                gait = CrawlerGaitNode(parameter_overrides=[
                    sim_time, Parameter("gait", value="file"),
                    Parameter("gait_file", value=str(gait_file)), Parameter("periods", value=1),
                    Parameter("segments", value=n), *model])
                nodes.append(gait)
            if going() and viewer is not None:  # --view: a subscriber node in this process
                from rclpy.node import Node

                nodes.append(Node("crawler_viewer"))
                viewer.attach(nodes[-1])
            if going() and args.live:
                from ..nodes.foxglove_node import CrawlerFoxgloveNode

                viewer = CrawlerFoxgloveNode(parameter_overrides=[
                    Parameter("port", value=args.port)])
                nodes.append(viewer)
                print(f"live view: {viewer.bridge.url} (Foxglove: Open connection -> "
                      "Foxglove WebSocket; layout: docs/foxglove-layout.json)", flush=True)
            if going():
                _spin(args, nodes, recorder, sim, gait, duration_s, going)
        finally:
            played.signal = stopping.requested()
            if sim is not None:
                played.reached = timebase.seconds(sim.engine.node_now_ns())
            legs = recorder.resolve_topic_name("state/legs") if recorder is not None else ""
            for node in reversed(nodes):
                destroy(node)  # the recorder last: it closes the bag
            rclpy.try_shutdown()
            if recorder is not None:
                played.failure = recorder.error
                played.states = recorder.writer.durable_topics.get(legs, 0)
    return played


def _spin(args: argparse.Namespace, nodes: list[Any], recorder: Any, sim: Any, gait: Any,
          duration_s: float, going: Callable[[], bool]) -> None:
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    # nothing moves until the recorder is subscribed to every topic of the run
    wanted = {recorder.resolve_topic_name(t) for t in RECORDED}
    ready = time.monotonic() + 20.0
    while not wanted <= set(recorder.received) and time.monotonic() < ready and going():
        executor.spin_once(timeout_sec=0.02)
    if args.live and going():
        _wait_for_viewer(executor, nodes[-1].bridge, going)
    if not going():
        return
    sim.set_paused(False)
    # bounded in time: real time with room to spare, or at least 500 ticks/s
    deadline = time.monotonic() + (duration_s * 3 + 60 if args.real_time
                                   else 120 + duration_s * 100 / 500)
    while not gait.finished and time.monotonic() < deadline and going():  # bounded in time
        executor.spin_once(timeout_sec=0.05)
    settle = time.monotonic() + 0.5
    while time.monotonic() < settle and going():  # the last states reach the recorder
        executor.spin_once(timeout_sec=0.01)
    if not gait.finished and going():
        print("crawler-ros: warning: the gait did not finish in time", file=sys.stderr)


#: --live: how long the demo waits for a Foxglove client before it runs anyway.
VIEWER_WAIT_S = 120.0


def _wait_for_viewer(executor: Executor, bridge: LiveBridge, going: Callable[[], bool]
                     ) -> None:
    """Hold the (paused) run until a Foxglove client subscribes, at most VIEWER_WAIT_S."""
    print(f"waiting up to {VIEWER_WAIT_S:.0f} s for Foxglove to connect (Ctrl-C to stop)",
          flush=True)
    deadline = time.monotonic() + VIEWER_WAIT_S
    while (not bridge.subscribed.is_set()
           and time.monotonic() < deadline and going()):
        executor.spin_once(timeout_sec=0.05)
    if not bridge.subscribed.is_set() and going():
        print("no Foxglove client connected: running anyway", flush=True)


def _report(args: argparse.Namespace, gaits: list[str], output: Path, tau: float,
            elapsed: float) -> int:
    from ..analysis import load_run, resimulate
    from .plot import plot_run

    run = load_run(output)
    if not run.legs:
        raise ModelError("output", f"{output} holds no crawler states: the run did not start")
    legs = {s: pos for s, pos, _v, _e in run.legs}
    stamps = sorted(legs)
    blocks = []  # (gait, period, start of its block) on the recording's time
    start = stamps[0]
    for g in gaits:
        period_ns = to_ns(sum(s.duration for s in gait_steps(g, args.amplitude, tau,
                                                           args.segments)))
        blocks.append((g, period_ns, start))
        start += args.periods * period_ns
    figure = _beside(output, f".{args.figure_format}")
    plot_run(run, figure, title=f"crawler-ros demo: {', '.join(gaits)} "
                                f"(amplitude {args.amplitude:g})",
             marks=[(b, g) for g, _p, b in blocks], dpi=args.dpi)
    resim = resimulate(run)
    print(f"recorded {output} ({len(run.legs)} states), plot {figure}")
    for g, period_ns, block in blocks:
        end = block + args.periods * period_ns  # the end of this gait's block ...
        start = end - period_ns  # ... and of its last full period
        first = min((s for s in stamps if s >= start), default=None)
        last = min((s for s in stamps if s >= end), default=None)
        if first is None or last is None:
            continue
        a, b = legs[first], legs[last]
        measured = sum(y - x for x, y in zip(a, b)) / len(a)
        want = closed_forms.displacement(g, args.amplitude, args.segments,
                                         fm=args.friction_backward)
        form = f"closed form {want:+.6f}" if want is not None else "no closed form"
        way = "backward" if measured < -1e-9 else "forward" if measured > 1e-9 else "still"
        print(f"  {g:<18} displacement per period {measured:+.6f} ({form}; {way})")
    deviation = max(resim.max_leg_deviation, resim.max_tension_deviation)
    print(f"  events {resim.events}, energy dissipated {resim.dissipated:.6g}, "
          f"re-simulation deviation {deviation:.3g}")
    print(f"  took {elapsed:.1f} s")
    return 0
