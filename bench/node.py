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
Run: ``python bench/node.py`` (``--seconds`` per measurement, default 5).
``--against DIR`` compares with another source tree of the package (e.g. ``git archive`` of
an older commit, its kernel built in place): sim and lock-step ticks/s of both trees,
interleaved round by round on the same machine, and their ratio.
"""

from __future__ import annotations

import argparse
import os
import random
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE / "test"))
sys.path.insert(0, str(HERE))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

import subprocess  # noqa: E402
from collections.abc import Callable, Iterator  # noqa: E402
from contextlib import contextmanager  # noqa: E402

from ros_helpers import Client, Domain, NodeProcess, ros_env, wait_until  # noqa: E402

from crawler_ros.model import Crawler, CrawlerParams  # noqa: E402


def bare_solver_ticks_per_second(seconds: float) -> float:
    crawler = Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5), record_events=False)
    rates = [(0.0, -8.0), (8.0, 0.0), (-8.0, 8.0)]
    ticks, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(1000):
            crawler.advance(rates[(ticks // 100) % 3], 1e-3)
            ticks += 1
    return ticks / (time.perf_counter() - t0)


@contextmanager
def session(client_name: str, start: Callable[[int], NodeProcess | subprocess.Popen],
            ) -> Iterator[tuple[Client, NodeProcess | subprocess.Popen]]:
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
            proc.terminate()
            proc.wait(10)
        domain.close()


def sim_node(args: list[str], log_dir: Path, label: str) -> Callable[[int], NodeProcess]:
    """A ``session`` starter for ``crawler_sim --ros-args -p ARG ...``."""
    params = [x for a in args for x in ("-p", a)]
    return lambda domain: NodeProcess("crawler_sim", ["--ros-args", *params], domain, log_dir,
                                      label)


def python_process(code: str, log_dir: Path, *argv: str) -> Callable[[int], subprocess.Popen]:
    """A ``session`` starter for a bare rclpy script."""
    return lambda domain: subprocess.Popen([sys.executable, "-c", code, *argv],
                                           env=ros_env(domain, log_dir))


def counted_rate(count: Callable[[], int], seconds: float) -> float:
    """Increments of ``count()`` per second over ``seconds``, after a 1 s warm-up."""
    wait_until(lambda: False, 1.0)
    c0, t0 = count(), time.perf_counter()
    wait_until(lambda: False, seconds)
    return (count() - c0) / (time.perf_counter() - t0)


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


RELAY = """
import sys
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
rclpy.init()
node = rclpy.create_node("bench_relay")
qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
pub = node.create_publisher(JointState, "state/segments", qos)
last = [0.0, 0.0]
def on_command(msg):
    last[:] = msg.data
def tick():
    out = JointState(name=["segment_1", "segment_2"], position=[0.0, 0.0],
                     velocity=list(last), effort=[0.0, 0.0])
    out.header.stamp = node.get_clock().now().to_msg()
    pub.publish(out)
node.create_subscription(Float64MultiArray, "actuation/eps_rate", on_command, qos)
node.create_timer(1.0 / float(sys.argv[1]), tick)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""


def latency(rate: float, seconds: float, log_dir: Path,
            relay: bool = False) -> tuple[list[float], int]:
    """Command-to-state latencies (ms) of the commands seen in ``state/segments``; sent.

    ``relay``: measure the bare rclpy relay instead of ``crawler_sim``.
    """
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    start = (python_process(RELAY, log_dir, str(rate)) if relay else
             sim_node([f"rate:={rate}", "command_timeout:=0.0", "max_eps_rate:=1e6"], log_dir,
                      f"latency_{rate:g}"))
    sent: dict[float, int] = {}
    seen: dict[float, int] = {}

    def on_state(msg: JointState) -> None:
        v = msg.velocity[0]
        if v in sent and v not in seen:
            seen[v] = time.perf_counter_ns()

    with session("bench_latency", start) as (client, _node):
        client.subscribe(JointState, "state/segments", callback=on_state)
        pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
        assert wait_until(lambda: client.count("state/segments") > 5, 30.0), "no state"
        assert wait_until(lambda: pub.get_subscription_count() > 0, 10.0)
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
        wait_until(lambda: len(seen) >= len(sent), 2.0)
    return [(seen[v] - sent[v]) * 1e-6 for v in seen], len(sent)


def diagnostics_rate(client: Client, seconds: float) -> float:
    from diagnostic_msgs.msg import DiagnosticArray

    box = client.subscribe(DiagnosticArray, "/diagnostics")
    wait_until(lambda: len(box) >= 2, 10.0)  # skip the start-up window
    start = len(box)
    wait_until(lambda: False, seconds)
    ticks = []
    for msg in list(box)[start:]:
        values = {kv.key: kv.value for kv in msg.status[0].values}
        ticks.append(float(values["tick_rate_hz"]))
    return sum(ticks) / max(len(ticks), 1)


def sim_rate(seconds: float, every: int, log_dir: Path) -> float:
    start = sim_node(["clock_mode:=sim", "real_time_factor:=0.0", "rate:=1000.0",
                      f"publish_every:={every}"], log_dir, f"sim_{every}")
    with session("bench_sim", start) as (client, _node):
        return diagnostics_rate(client, seconds)


def lockstep_rate(seconds: float, log_dir: Path) -> float:
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    start = sim_node(["clock_mode:=lockstep", "real_time_factor:=0.0", "rate:=1000.0",
                      "command_timeout:=0.0"], log_dir, "lockstep")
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
        assert wait_until(ready.is_set, 30.0), node.output
        return counted_rate(lambda: answered[0], seconds)


ECHO = """
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
rclpy.init()
node = rclpy.create_node("bench_echo")
qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
pub = node.create_publisher(Float64MultiArray, "pong", qos)
node.create_subscription(Float64MultiArray, "ping", pub.publish, qos)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""


def ping_pong_rate(seconds: float, log_dir: Path) -> float:
    """Round trips per second between this process and a bare rclpy echo process."""
    from std_msgs.msg import Float64MultiArray

    with session("bench_ping", python_process(ECHO, log_dir)) as (client, _echo):
        pub = client.publisher(Float64MultiArray, "ping")
        count = [0]
        msg = Float64MultiArray(data=[0.0, -1.0])

        def on_pong(_m: Float64MultiArray) -> None:
            count[0] += 1
            pub.publish(msg)

        client.subscribe(Float64MultiArray, "pong", callback=on_pong)
        assert wait_until(lambda: pub.get_subscription_count() > 0, 30.0)
        wait_until(lambda: False, 1.0)
        pub.publish(msg)
        assert wait_until(lambda: count[0] > 0, 10.0)
        return counted_rate(lambda: count[0], seconds)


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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--against", metavar="DIR", help="another source tree to compare")
    parser.add_argument("--rounds", type=int, default=3, choices=range(1, 11))
    args = parser.parse_args()
    log_dir = Path(tempfile.mkdtemp(prefix="crawler_bench_"))
    os.environ.setdefault("ROS_LOG_DIR", str(log_dir))
    if args.against:
        return compare(str(Path(args.against).resolve()), args.seconds, args.rounds, log_dir)
    base = bare_solver_ticks_per_second(min(args.seconds, 3.0))
    print(f"baseline: bare solver {base:,.0f} ticks/s (Crawler.advance, this process)")
    print(f"{'measurement':<52}{'result':>22}{'vs baseline':>14}")
    late = timer_jitter(min(args.seconds, 3.0))
    print(f"{'baseline: 1 kHz sleep loop, lateness':<52}"
          f"{f'{percentile(late, 0.5):.2f} / {percentile(late, 0.99):.2f} ms':>22}"
          f"{'':>14}  (p99.9 {percentile(late, 0.999):.2f}, max {max(late):.2f} ms)")
    for rate in (100.0, 1000.0):
        for relay in (True, False):
            lat, sent = latency(rate, args.seconds, log_dir, relay)
            p50, p99, p999 = (percentile(lat, q) for q in (0.5, 0.99, 0.999))
            what = "baseline: rclpy relay" if relay else "crawler_sim wall"
            print(f"{f'{what} {rate:g} Hz latency p50 / p99 ({len(lat)}/{sent})':<52}"
                  f"{f'{p50:.2f} / {p99:.2f} ms':>22}{f'tick {1e3 / rate:g} ms':>14}"
                  f"  (p99.9 {p999:.2f}, max {max(lat):.2f} ms)")
    for every in (1, 10):
        r = sim_rate(args.seconds, every, log_dir)
        print(f"{f'sim rtf 0, publish_every {every}':<52}{f'{r:,.0f} ticks/s':>22}"
              f"{r / base:>13.3f}x")
    ping = ping_pong_rate(args.seconds, log_dir)
    print(f"{'baseline: rclpy ping-pong, two processes':<52}{f'{ping:,.0f} round trips/s':>22}")
    r = lockstep_rate(args.seconds, log_dir)
    print(f"{'lockstep, Python controller':<52}{f'{r:,.0f} ticks/s':>22}{r / base:>13.3f}x"
          f"  ({r / ping:.2f}x ping-pong)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
