"""Benchmark the simulator node over loopback DDS, in one run.

1. command-to-state latency in ``wall`` mode at 100 Hz and 1 kHz (p50 / p99): this process
   publishes a command with a unique value and times its first appearance in
   ``state/segments`` (the applied rate);
2. ticks per second in ``sim`` mode at ``real_time_factor`` 0, every topic published
   (``publish_every`` 1 and 10), read from the node's own /diagnostics;
3. ticks per second in ``lockstep`` with a Python controller (this process) answering each
   ``/clock`` message.

Baselines, same run: the bare solver (``Crawler.advance`` per tick, in this process); a bare
rclpy ping-pong with an echo process (the ceiling of any Python lock-step handshake); for the
latency, the machine's own timer jitter (a bare 1 kHz sleep loop, no ROS) and a bare rclpy
relay (a timer that republishes the last command as ``state/segments``: the least any Python
node that ticks can do), measured the same way as the simulator.
Run: ``python -m bench.node`` from the repository root (``--seconds`` per measurement,
default 5; ``--smoke``: a second each, the tests run it; ``--only sim`` one group).
``--against DIR`` compares with another source tree of the package (e.g. ``git archive`` of
an older commit, its kernel built in place): sim and lock-step ticks/s of both trees,
interleaved round by round on the same machine, and their ratio.

The sim figures are the node's own: the ``tick_rate_hz`` of the reports crawler_sim
publishes on /diagnostics once a second (the first one, whose window holds the start-up, is
left out). A figure that cannot be measured (the node never reports, no command comes back)
stops the run with exit 1 and one line (``bench.measure``), never a printed 0.
"""

from __future__ import annotations

import argparse
import os
import random
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from crawler_ros.model import Crawler, CrawlerParams

from .measure import NoMeasurement, measured, samples
from .testing import load

_ros = load("ros_helpers")  # the tests' own: a node process, a client, bounded waits
Client, Domain, NodeProcess, ros_env, wait_until = (
    _ros.Client, _ros.Domain, _ros.NodeProcess, _ros.ros_env, _ros.wait_until)

HERE = Path(__file__).resolve().parent
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
#: How long a node may take to start on a busy machine, and then to send its first report.
START_S = 60.0
FIRST_REPORT_S = 15.0
#: The wait for a node's first report in force (``--report-timeout``).
REPORT_WAIT = [FIRST_REPORT_S]
#: Events counted before a rate is measured (the handshake is in its stride).
WARM_UP = 100
#: Extra ``--ros-args`` for every crawler_sim started (``--node-args``).
NODE_ARGS: list[str] = []


def bare_solver_ticks_per_second(seconds: float) -> float:
    crawler = Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5), record_events=False)
    rates = [(0.0, -8.0), (8.0, 0.0), (-8.0, 8.0)]
    ticks, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(1000):
            crawler.advance(rates[(ticks // 100) % 3], 1e-3)
            ticks += 1
    return ticks / (time.perf_counter() - t0)


Process = NodeProcess | subprocess.Popen  # type: ignore[type-arg]


def ended(proc: Process) -> str | None:
    """Why ``proc`` is no longer running (its exit status and last line), or None."""
    if isinstance(proc, NodeProcess):
        if proc.alive():
            return None
        lines = proc.output.strip().splitlines()
        return f"exited with {proc.proc.returncode}" + (f": {lines[-1]}" if lines else "")
    return None if proc.poll() is None else f"exited with {proc.returncode}"


def wait_for(what: str, predicate: Callable[[], bool], timeout: float, proc: Process,
             why: str) -> None:
    """Wait (bounded) until ``predicate`` holds; stop the run naming ``what`` if it does not
    within ``timeout`` s (``why``) or if ``proc`` ends first."""
    wait_until(lambda: predicate() or ended(proc) is not None, timeout)
    if predicate():
        return
    gone = ended(proc)
    raise NoMeasurement(what, f"the node {gone}" if gone else f"{why} within {timeout:g} s")


@contextmanager
def session(client_name: str, start: Callable[[int], Process],
            ) -> Iterator[tuple[Client, Process]]:
    """A domain of its own, the process ``start(domain_id)`` runs in it, and a client; all
    torn down at the end."""
    domain = Domain()
    proc = start(domain.id)
    client = Client(domain.id, client_name)
    try:
        yield client, proc
    finally:
        client.close()
        if isinstance(proc, NodeProcess):
            proc.stop()
        else:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        domain.close()


def sim_node(args: list[str], log_dir: Path, label: str) -> Callable[[int], NodeProcess]:
    """A ``session`` starter for ``crawler_sim --ros-args -p ARG ... NODE_ARGS``."""
    params = [x for a in args for x in ("-p", a)]
    return lambda domain: NodeProcess("crawler_sim", ["--ros-args", *params, *NODE_ARGS],
                                      domain, log_dir, label)


def sim_up(node: Process, what: str) -> None:
    """Wait (bounded) until crawler_sim says it runs."""
    wait_for(what, lambda: "crawler_sim: N=" in getattr(node, "output", ""), START_S, node,
             "crawler_sim did not start")


def python_program(log_dir: Path, *argv: str) -> Callable[[int], subprocess.Popen]:
    """A ``session`` starter for a bare rclpy peer (``bench/_peers.py ARGV``)."""
    return lambda domain: subprocess.Popen([sys.executable, str(HERE / "_peers.py"), *argv],
                                           env=ros_env(domain, log_dir))


def counted_rate(count: Callable[[], int], seconds: float, what: str, proc: Process) -> float:
    """Increments of ``count()`` per second over ``seconds``, after WARM_UP of them."""
    wait_for(what, lambda: count() >= WARM_UP, 30.0, proc, f"not {WARM_UP} events")
    c0, t0 = count(), time.perf_counter()
    time.sleep(seconds)  # the window of the measurement: a rate is a count over time
    return measured((count() - c0) / (time.perf_counter() - t0), what,
                    f"nothing counted in {seconds:g} s")


def percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def timer_jitter(seconds: float, rate: float = 1000.0) -> list[float]:
    """Lateness (ms) of a bare ``rate`` Hz sleep loop in this process: the machine's floor."""
    late = []
    period = 1.0 / rate
    t0 = time.monotonic()
    for k in range(1, int(seconds * rate) + 1):  # bounded count
        target = t0 + k * period
        delay = target - time.monotonic()
        if delay > 0.0:
            time.sleep(delay)
        late.append((time.monotonic() - target) * 1e3)
    return late


def latency(rate: float, seconds: float, log_dir: Path,
            relay: bool = False) -> tuple[list[float], int]:
    """Command-to-state latencies (ms) of the commands seen in ``state/segments``; sent.

    ``relay``: measure the bare rclpy relay instead of ``crawler_sim``.
    """
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    start = (python_program(log_dir, "relay", str(rate)) if relay else
             sim_node([f"rate:={rate}", "command_timeout:=0.0", "max_eps_rate:=1e6"], log_dir,
                      f"latency_{rate:g}"))
    what = f"{'the rclpy relay' if relay else 'crawler_sim'}'s latency at {rate:g} Hz"
    sent: dict[float, int] = {}
    seen: dict[float, int] = {}

    def on_state(msg: JointState) -> None:
        v = msg.velocity[0]
        if v in sent and v not in seen:
            seen[v] = time.perf_counter_ns()

    with session("bench_latency", start) as (client, node):
        client.subscribe(JointState, "state/segments", callback=on_state)
        pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
        wait_for(what, lambda: client.count("state/segments") > 5, START_S, node,
                 "no state/segments")
        wait_for(what, lambda: pub.get_subscription_count() > 0, 10.0, node,
                 "the command topic did not match")
        rng = random.Random(1)
        deadline = time.monotonic() + seconds
        k = 0
        while time.monotonic() < deadline:  # bounded by time
            k += 1
            value = float(k)
            sent[value] = time.perf_counter_ns()
            pub.publish(Float64MultiArray(data=[value, 0.0]))
            # 1.5 to 3.5 ticks apart: each command gets a tick of its own (none overwritten)
            time.sleep(rng.uniform(1.5, 3.5) / rate)
        wait_until(lambda: len(seen) >= len(sent), 2.0)  # the last ones may be on their way
    lat = [(seen[v] - sent[v]) * 1e-6 for v in seen]
    samples(lat, what, f"none of the {len(sent)} commands came back in state/segments")
    return lat, len(sent)


def diagnostics_rate(client: Client, node: Process, reports: int, what: str) -> float:
    """The mean ``tick_rate_hz`` of ``reports`` of crawler_sim's /diagnostics reports, after
    its first (whose window holds the start-up)."""
    from diagnostic_msgs.msg import DiagnosticArray

    box = client.subscribe(DiagnosticArray, "/diagnostics")

    def rates() -> list[float]:
        return [float(kv.value) for m in list(box) for s in m.status if "crawler_sim" in s.name
                for kv in s.values if kv.key == "tick_rate_hz"]

    sim_up(node, what)
    wait_for(what, lambda: len(rates()) >= 1, REPORT_WAIT[0], node,
             "crawler_sim runs but no report of it came on /diagnostics")
    wait_for(what, lambda: len(rates()) >= 1 + reports, 3.0 * reports + REPORT_WAIT[0], node,
             f"fewer than {reports} more reports on /diagnostics")
    window = samples(rates()[1:1 + reports], what)
    return measured(sum(window) / len(window), what, f"crawler_sim reported {window}")


def sim_rate(seconds: float, every: int, log_dir: Path) -> float:
    start = sim_node(["clock_mode:=sim", "real_time_factor:=0.0", "rate:=1000.0",
                      f"publish_every:={every}"], log_dir, f"sim_{every}")
    with session("bench_sim", start) as (client, node):
        return diagnostics_rate(client, node, max(1, round(seconds)),
                                f"sim ticks/s at publish_every {every}")


def lockstep_rate(seconds: float, log_dir: Path) -> float:
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    start = sim_node(["clock_mode:=lockstep", "real_time_factor:=0.0", "rate:=1000.0",
                      "command_timeout:=0.0"], log_dir, "lockstep")
    what = "lock-step ticks/s"
    with session("bench_lockstep", start) as (client, node):
        pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
        answered = [0]
        ready = threading.Event()
        msg = Float64MultiArray(data=[0.0, -1.0])

        def on_clock(_clock: Clock) -> None:
            if not ready.is_set():
                wait_until(lambda: pub.get_subscription_count() > 0, 10.0)
                ready.set()
            pub.publish(msg)
            answered[0] += 1

        client.subscribe(Clock, "/clock", callback=on_clock)
        wait_for(what, ready.is_set, START_S, node, "no /clock from crawler_sim")
        return counted_rate(lambda: answered[0], seconds, what, node)


def ping_pong_rate(seconds: float, log_dir: Path) -> float:
    """Round trips per second between this process and a bare rclpy echo process."""
    from std_msgs.msg import Float64MultiArray

    what = "rclpy ping-pong round trips/s"
    with session("bench_ping", python_program(log_dir, "echo")) as (client, echo):
        pub = client.publisher(Float64MultiArray, "ping")
        count = [0]
        msg = Float64MultiArray(data=[0.0, -1.0])

        def on_pong(_m: Float64MultiArray) -> None:
            count[0] += 1
            pub.publish(msg)

        client.subscribe(Float64MultiArray, "pong", callback=on_pong)
        # both ways matched: the one ping that starts the chain is not lost
        wait_for(what, lambda: pub.get_subscription_count() > 0 and client.matched("pong"),
                 START_S, echo, "the echo did not match")
        pub.publish(msg)
        return counted_rate(lambda: count[0], seconds, what, echo)


@contextmanager
def tree(path: str | None) -> Iterator[None]:
    """Node processes started inside run the package from ``path`` (None: this tree)."""
    old = os.environ.get("PYTHONPATH")
    if path is not None:
        os.environ["PYTHONPATH"] = path
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old


def compare(other: str, seconds: float, rounds: int, log_dir: Path) -> int:
    """This tree against ``other``, interleaved: medians of ``rounds`` runs each."""
    import statistics

    cases: list[tuple[str, Callable[[], float]]] = [
        ("sim rtf 0, publish_every 1", lambda: sim_rate(seconds, 1, log_dir)),
        ("sim rtf 0, publish_every 10", lambda: sim_rate(seconds, 10, log_dir)),
        ("lockstep, Python controller", lambda: lockstep_rate(seconds, log_dir))]
    print(f"{'ticks/s (median of ' + str(rounds) + ')':<36}{'this tree':>12}{'other':>12}"
          f"{'ratio':>8}")
    for name, run in cases:
        ours: list[float] = []
        theirs: list[float] = []
        for _ in range(rounds):  # bounded; interleaved so that load hits both alike
            with tree(other):
                theirs.append(run())
            with tree(None):
                ours.append(run())
        a, b = statistics.median(ours), statistics.median(theirs)
        print(f"{name:<36}{a:>12,.0f}{b:>12,.0f}{a / b:>8.2f}")
    return 0


GROUPS = ("latency", "sim", "lockstep")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0,
                        help="per measurement (default 5)")
    parser.add_argument("--smoke", action="store_true",
                        help="a second per measurement; latency at 1 kHz, sim at "
                             "publish_every 1 only")
    parser.add_argument("--only", choices=GROUPS, action="append",
                        help="measure this group only (with its baselines); repeatable")
    parser.add_argument("--node-args", default="", metavar="ARGS",
                        help="more --ros-args for every crawler_sim, e.g. '-r __ns:=/x'")
    parser.add_argument("--report-timeout", type=float, default=FIRST_REPORT_S,
                        metavar="SECONDS", help="how long a node's first /diagnostics report "
                        f"may take (default {FIRST_REPORT_S:g})")
    parser.add_argument("--against", metavar="DIR", help="another source tree to compare")
    parser.add_argument("--rounds", type=int, default=3, choices=range(1, 11))
    args = parser.parse_args()
    seconds = 1.0 if args.smoke else args.seconds
    groups = set(args.only or GROUPS)
    NODE_ARGS[:] = shlex.split(args.node_args)
    REPORT_WAIT[0] = args.report_timeout
    log_dir = Path(tempfile.mkdtemp(prefix="crawler_bench_"))
    os.environ.setdefault("ROS_LOG_DIR", str(log_dir))
    if args.against:
        return compare(str(Path(args.against).resolve()), seconds, args.rounds, log_dir)
    base = measured(bare_solver_ticks_per_second(min(seconds, 3.0)), "the bare solver")
    print(f"baseline: bare solver {base:,.0f} ticks/s (Crawler.advance, this process)")
    print(f"{'measurement':<52}{'result':>22}{'vs baseline':>14}", flush=True)
    if "latency" in groups:
        late = timer_jitter(min(seconds, 3.0))
        print(f"{'baseline: 1 kHz sleep loop, lateness':<52}"
              f"{f'{percentile(late, 0.5):.2f} / {percentile(late, 0.99):.2f} ms':>22}"
              f"{'':>14}  (p99.9 {percentile(late, 0.999):.2f}, max {max(late):.2f} ms)",
              flush=True)
        for rate in (1000.0,) if args.smoke else (100.0, 1000.0):
            for relay in (True, False):
                lat, sent = latency(rate, seconds, log_dir, relay)
                p50, p99, p999 = (percentile(lat, q) for q in (0.5, 0.99, 0.999))
                what = "baseline: rclpy relay" if relay else "crawler_sim wall"
                print(f"{f'{what} {rate:g} Hz latency p50 / p99 ({len(lat)}/{sent})':<52}"
                      f"{f'{p50:.2f} / {p99:.2f} ms':>22}{f'tick {1e3 / rate:g} ms':>14}"
                      f"  (p99.9 {p999:.2f}, max {max(lat):.2f} ms)", flush=True)
    if "sim" in groups:
        for every in (1,) if args.smoke else (1, 10):
            r = sim_rate(seconds, every, log_dir)
            print(f"{f'sim rtf 0, publish_every {every}':<52}{f'{r:,.0f} ticks/s':>22}"
                  f"{r / base:>13.3f}x", flush=True)
    if "lockstep" in groups:
        ping = ping_pong_rate(seconds, log_dir)
        print(f"{'baseline: rclpy ping-pong, two processes':<52}"
              f"{f'{ping:,.0f} round trips/s':>22}", flush=True)
        r = lockstep_rate(seconds, log_dir)
        print(f"{'lockstep, Python controller':<52}{f'{r:,.0f} ticks/s':>22}"
              f"{r / base:>13.3f}x  ({r / ping:.2f}x ping-pong)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
