"""Benchmark the recorder: loss over loopback DDS, and write-only throughput.

1. A sender process (``bench/_sender.py``) publishes JointState messages on ``/bench`` at
   1k, 5k, 10k and 20k msg/s for ``--seconds`` each; ``crawler_recorder`` records them; sent
   vs recorded counts. The sender's history is 10k deep: a keep-last writer overwrites what a
   briefly lagging reader has not acknowledged (measured: with depth 1000, 0.03% lost at 10k
   msg/s). The recorder is stopped once it reports (on /diagnostics) every message received,
   or two reports in a row with the same count (what it lost stays lost).
2. Write-only: ``BagWriter.write`` of pre-serialized messages against the plain ``mcap``
   writer's ``add_message`` (zstd, same chunk size), same process, same run.
3. Read-only: ``BagReader.messages`` (bounded, CRC-checked: ``crawler_ros.bag.mcapio``)
   against the ``mcap`` package's own reader (``iter_messages``, log-time order) on the
   same file, same run.

Run: ``python -m bench.recorder`` from the repository root (``--seconds 10`` is the
default; ``--smoke``: 20k messages, 1k msg/s for a second, the tests run it).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .measure import NoMeasurement, measured
from .testing import load

_ros = load("ros_helpers")  # the tests' own: a node process, a client, bounded waits
Client, Domain, NodeProcess, received, ros_env, wait_until = (
    _ros.Client, _ros.Domain, _ros.NodeProcess, _ros.received, _ros.ros_env, _ros.wait_until)

HERE = Path(__file__).resolve().parent
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


def loss(rate: float, seconds: float, log_dir: Path) -> tuple[int, int, float]:
    """(sent, recorded, seconds of sending) at ``rate`` msg/s."""
    from diagnostic_msgs.msg import DiagnosticArray

    from crawler_ros.bag import BagReader

    what = f"the recorder at {rate:g} msg/s"
    domain = Domain()
    client = Client(domain.id, "bench_recorder")
    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    bag = log_dir / f"bench_{int(rate)}"
    rec = NodeProcess("crawler_recorder", ["--ros-args", "-p", f"output:={bag}",
                                           "-p", "topics:=['/bench']"], domain.id, log_dir,
                      f"rec_{int(rate)}")
    try:
        if not wait_until(lambda: "recording to" in rec.output, 60.0):
            raise NoMeasurement(what, f"crawler_recorder did not start: {rec.output[-300:]}")
        out = subprocess.run([sys.executable, str(HERE / "_sender.py"), str(rate),
                              str(seconds)], env=ros_env(domain.id, log_dir),
                             capture_output=True, text=True, timeout=seconds + 60)
        if out.returncode != 0:
            raise NoMeasurement(what, f"the sender failed: {out.stderr.strip()[-300:]}")
        sent, elapsed = int(out.stdout.split()[0]), float(out.stdout.split()[1])
        # the recorder's queue may still hold a backlog: wait until it has received every
        # message, or two of its reports from now on say the same (what it lost stays lost)
        after = len(diags)

        def drained() -> bool:
            counts = [int(kv.value) for m in list(diags)[after:] for s in m.status
                      if "crawler_recorder" in s.name for kv in s.values
                      if kv.key == "received /bench"]
            return bool(counts) and (counts[-1] >= sent or counts[-2:] == [counts[-1]] * 2)

        if not wait_until(drained, 60.0):
            raise NoMeasurement(what, f"no report from crawler_recorder (received "
                                      f"{received(diags, '/bench')} of {sent})")
        rec.stop(signal.SIGINT)
        recorded = BagReader(bag).topics()["/bench"].count
        return sent, recorded, elapsed
    finally:
        rec.stop()
        client.close()
        domain.close()


def write_only(count: int, log_dir: Path) -> tuple[float, float]:
    from mcap.writer import CompressionType, Writer

    from crawler_ros.bag import BagWriter, QosProfile

    data = bytes(range(200)) * 1  # a JointState-sized payload
    bag = BagWriter(log_dir / "write_only")
    bag.add_topic("/bench", "sensor_msgs/msg/JointState", [QosProfile()])
    t0 = time.perf_counter()
    for k in range(count):
        bag.write("/bench", data, k)
    bag.close()
    ours = count / (time.perf_counter() - t0)
    with open(log_dir / "plain.mcap", "wb") as f:
        w = Writer(f, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
        w.start(profile="ros2")
        schema = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", b"")
        channel = w.register_channel("/bench", "cdr", schema)
        t0 = time.perf_counter()
        for k in range(count):
            w.add_message(channel, k, data, k, 0)
        w.finish()
        plain = count / (time.perf_counter() - t0)
    return ours, plain


def read_only(log_dir: Path) -> tuple[float, float, int]:
    """Messages/s of our bounded reader and of mcap's reader, on the write-only bag."""
    from mcap.reader import make_reader

    from crawler_ros.bag import BagReader

    bag = log_dir / "write_only"
    t0 = time.perf_counter()
    n = sum(1 for _ in BagReader(bag).messages())
    ours = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    with open(bag / "write_only_0.mcap", "rb") as f:
        m = sum(1 for _ in make_reader(f).iter_messages(log_time_order=True))
    plain = m / (time.perf_counter() - t0)
    return ours, plain, n


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="per rate (default 10)")
    parser.add_argument("--rates", default="1000,5000,10000,20000")
    parser.add_argument("--smoke", action="store_true",
                        help="20k messages written and read, 1k msg/s for a second")
    args = parser.parse_args()
    count, seconds, rates = ((20_000, 1.0, "1000") if args.smoke else
                             (200_000, args.seconds, args.rates))
    log_dir = Path(tempfile.mkdtemp(prefix="crawler_bench_rec_"))
    os.environ.setdefault("ROS_LOG_DIR", str(log_dir))
    ours, plain = (measured(r, f"{w} writes/s") for r, w in
                   zip(write_only(count, log_dir), ("BagWriter", "the mcap writer")))
    print(f"write-only, {count // 1000}k messages: BagWriter {ours:,.0f} msg/s, plain mcap "
          f"writer {plain:,.0f} msg/s, ratio {plain / ours:.2f}x (target <= 2x)", flush=True)
    r_ours, r_plain, n = read_only(log_dir)
    measured(r_ours, "BagReader reads/s")
    measured(r_plain, "mcap reader reads/s")
    print(f"read-only, {n // 1000}k messages: BagReader (bounded, CRC-checked) {r_ours:,.0f} "
          f"msg/s, mcap's reader {r_plain:,.0f} msg/s, ratio {r_plain / r_ours:.2f}x",
          flush=True)
    print(f"{'offered msg/s':>14}{'sent':>10}{'recorded':>10}{'lost':>8}{'achieved msg/s':>16}")
    for rate in (float(r) for r in rates.split(",")):
        sent, recorded, elapsed = loss(rate, seconds, log_dir)
        achieved = measured(sent / elapsed if elapsed > 0 else 0.0, f"sending at {rate:g} msg/s")
        print(f"{rate:>14,.0f}{sent:>10}{recorded:>10}{sent - recorded:>8}"
              f"{achieved:>16,.0f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
