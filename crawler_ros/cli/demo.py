"""``crawler-ros demo``: simulator, gait and recorder together, then a plot and a summary.

All three nodes run in this one process on one executor: the simulator in ``lockstep``
(as fast as possible unless ``--live``), the gait answering every ``/clock`` tick, the
recorder writing everything to a bag. Then the bag is read back, re-simulated, plotted.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import yaml

from ..bag import new_bag_path
from ..model import ModelError
from ..model.strategies import GAITS, gait_steps
from ..ros_env import Domain, localhost_only

#: The topics the recorder must have subscribed to before the demo starts moving.
RECORDED = ("state/legs", "state/segments", "state/regime", "state/events", "state/model",
            "state/centroid", "/clock", "actuation/eps_rate", "gait/phase")

DIRECTION = {"backward": "backward", "forward": "forward", "both_ways": "forward",
             "both_ways_reverse": "forward", "sawtooth": "forward", "lean": "backward"}


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register ``demo``."""
    p = sub.add_parser("demo", help="run simulator + gait + recorder; write a bag and a plot")
    p.add_argument("--gait", default="backward,forward",
                   help="gait, or two gaits played one after the other (default: "
                        "backward,forward)")
    p.add_argument("--amplitude", type=float, default=6.0, help="eta*tau (default 6)")
    p.add_argument("--periods", type=int, default=4, help="periods of each gait (default 4)")
    p.add_argument("--segments", type=int, default=2, help="N (default 2)")
    p.add_argument("--friction-backward", type=float, default=1.5, help="F- (F+ = 1)")
    p.add_argument("--output", type=Path, default=None,
                   help="bag directory (default: a new runs/demo_<timestamp>)")
    p.add_argument("--live", action="store_true", help="real time instead of fast as possible")
    p.set_defaults(func=run)


def expected(gait: str, amp: float, fm: float, n: int) -> float | None:
    """MODEL.md's closed form per period (k = L = F+ = 1), where one exists."""
    if n != 2 or not 1.0 < fm < 2.0:
        return None
    forms = {"backward": -max(0.0, amp - (4 * fm - 2)),
             "forward": max(0.0, amp - (5 - fm) / 2)}
    if gait in ("both_ways", "both_ways_reverse") and amp >= 3 * fm:
        return 2 * fm - 1
    return forms.get(gait)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``crawler-ros demo``."""
    gaits = [g.strip() for g in args.gait.split(",") if g.strip()]
    for g in gaits:
        if g not in GAITS and g != "lean":
            raise ModelError("gait", f"unknown gait {g!r}")
    if args.periods < 1:
        raise ModelError("periods", "must be >= 1")
    n = args.segments
    tau = 0.5
    phases = [s for g in gaits for s in gait_steps(g, args.amplitude, tau, n) * args.periods]
    output: Path = args.output or new_bag_path("runs", "demo")
    if output.exists():
        raise ModelError("output", f"{output} exists; a recording is never overwritten")
    output.parent.mkdir(parents=True, exist_ok=True)
    gait_file = output.with_suffix(".gait.yaml")
    gait_file.write_text(yaml.safe_dump([{"duration": s.duration, "eps_rate": list(s.eps_rate)}
                                         for s in phases]))
    localhost_only()
    domain = None
    if "ROS_DOMAIN_ID" not in os.environ:
        domain = Domain()
        os.environ["ROS_DOMAIN_ID"] = str(domain.id)
    t0 = time.monotonic()
    try:
        _play(args, n, gait_file, output, sum(s.duration for s in phases))
    finally:
        if domain is not None:
            domain.close()
    elapsed = time.monotonic() - t0
    return _report(args, gaits, output, tau, elapsed)


def _play(args: argparse.Namespace, n: int, gait_file: Path, output: Path,
          duration_s: float) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from ..nodes.gait_node import CrawlerGaitNode
    from ..nodes.recorder_node import CrawlerRecorderNode
    from ..nodes.runner import destroy
    from ..nodes.sim_node import CrawlerSimNode

    model = [Parameter("stiffness", value=[1.0] * n), Parameter("rest_length", value=[1.0] * n),
             Parameter("friction_forward", value=[1.0]),
             Parameter("friction_backward", value=[args.friction_backward])]
    sim_time = Parameter("use_sim_time", value=True)
    rclpy.init(args=[])
    nodes = []
    try:
        nodes.append(CrawlerRecorderNode(parameter_overrides=[
            Parameter("output", value=str(output)), sim_time]))
        nodes.append(CrawlerSimNode(parameter_overrides=[
            Parameter("clock_mode", value="lockstep"), Parameter("rate", value=100.0),
            Parameter("real_time_factor", value=1.0 if args.live else 0.0),
            Parameter("command_timeout", value=0.0), Parameter("lockstep_timeout", value=5.0),
            Parameter("start_paused", value=True), *model]))
        sim = nodes[-1]
        gait = CrawlerGaitNode(parameter_overrides=[
            sim_time, Parameter("gait", value="file"),
            Parameter("gait_file", value=str(gait_file)), Parameter("periods", value=1),
            Parameter("segments", value=n), *model])
        nodes.append(gait)
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        # nothing moves until the recorder is subscribed to every topic of the run
        recorder = nodes[0]
        wanted = {recorder.resolve_topic_name(t) for t in RECORDED}
        ready = time.monotonic() + 20.0
        while not wanted <= set(recorder.received) and time.monotonic() < ready:
            executor.spin_once(timeout_sec=0.02)
        sim.set_paused(False)
        deadline = time.monotonic() + (duration_s * 3 + 60 if args.live else 120)
        while not gait.finished and time.monotonic() < deadline:  # bounded in time
            executor.spin_once(timeout_sec=0.05)
        settle = time.monotonic() + 0.5
        while time.monotonic() < settle:  # the last states reach the recorder
            executor.spin_once(timeout_sec=0.01)
        if not gait.finished:
            print("crawler-ros: warning: the gait did not finish in time", file=sys.stderr)
    finally:
        for node in reversed(nodes):
            destroy(node)
        rclpy.try_shutdown()


def _report(args: argparse.Namespace, gaits: list[str], output: Path, tau: float,
            elapsed: float) -> int:
    from ..analysis import load_run, resimulate
    from .plot import plot_run

    run = load_run(output)
    figure = output.with_suffix(".png")
    plot_run(run, figure, title=f"crawler-ros demo: {', '.join(gaits)} "
                                f"(amplitude {args.amplitude:g})")
    resim = resimulate(run)
    legs = {s: pos for s, pos, _v, _e in run.legs}
    stamps = sorted(legs)
    print(f"recorded {output} ({len(run.legs)} states), plot {figure}")
    end = stamps[0]
    for g in gaits:
        period_ns = round(sum(s.duration for s in gait_steps(g, args.amplitude, tau,
                                                             args.segments)) * 1e9)
        end += args.periods * period_ns  # the end of this gait's block ...
        start = end - period_ns  # ... and of its last full period
        have = min((s for s in stamps if s >= start), default=None), \
            min((s for s in stamps if s >= end), default=None)
        if None in have:
            continue
        a, b = legs[have[0]], legs[have[1]]
        measured = sum(y - x for x, y in zip(a, b)) / len(a)
        want = expected(g, args.amplitude, args.friction_backward, args.segments)
        form = f"closed form {want:+.6f}" if want is not None else "no closed form"
        print(f"  {g:<18} displacement per period {measured:+.6f} ({form}; "
              f"{DIRECTION.get(g, '')})")
    deviation = max(resim.max_leg_deviation, resim.max_tension_deviation)
    print(f"  events {resim.events}, energy dissipated {resim.dissipated:.6g}, "
          f"re-simulation deviation {deviation:.3g}")
    print(f"  took {elapsed:.1f} s")
    return 0
