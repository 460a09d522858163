"""Benchmark the recorder: loss over loopback DDS, and write-only throughput.

1. A sender process publishes JointState messages on ``/bench`` at 1k, 5k, 10k and 20k msg/s
   for ``--seconds`` each; ``crawler_recorder`` records them; sent vs recorded counts. The
   sender's history is 10k deep: a keep-last writer overwrites what a briefly lagging reader
   has not acknowledged (measured: with depth 1000, 0.03% lost at 10k msg/s).
   The recorder gets ``DRAIN_S`` seconds after the last message before it is stopped.
2. Write-only: ``BagWriter.write`` of pre-serialized messages against the plain ``mcap``
   writer's ``add_message`` (zstd, same chunk size), same process, same run.
3. Read-only: ``BagReader.messages`` (bounded, CRC-checked: ``crawler_ros.bag.mcapio``)
   against the ``mcap`` package's own reader (``iter_messages``, log-time order) on the
   same file, same run.

Run: ``python bench/recorder.py`` (``--seconds 10`` is the default).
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

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE / "test"))
sys.path.insert(0, str(HERE))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

from ros_helpers import Domain, NodeProcess, ros_env, wait_until  # noqa: E402

SENDER = r"""
import sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node("bench_sender")
pub = node.create_publisher(JointState, "/bench",
                            QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
msg = JointState(name=["leg_1", "leg_2", "leg_3"], position=[0.0, 1.0, 2.0],
                 velocity=[0.0] * 3, effort=[0.0] * 3)
data = serialize_message(msg)
deadline = time.monotonic() + 20.0
while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
    time.sleep(0.01)
time.sleep(0.5)
sent, t0 = 0, time.monotonic()
batch = max(1, int(rate / 1000))
while True:
    now = time.monotonic() - t0
    if now >= seconds:
        break
    due = int(now * rate)
    while sent < due:
        for _ in range(min(batch, due - sent)):
            pub.publish(data)
            sent += 1
    time.sleep(0.0005)
elapsed = time.monotonic() - t0
time.sleep(3.0)  # stay up until a lagging reader has everything (reliable delivery)
print(sent, elapsed, flush=True)
"""


DRAIN_S = 3.0


def loss(rate: float, seconds: float, log_dir: Path) -> tuple[int, int, float]:
    from crawler_ros.bag import BagReader

    domain = Domain()
    bag = log_dir / f"bench_{int(rate)}"
    rec = NodeProcess("crawler_recorder", ["--ros-args", "-p", f"output:={bag}",
                                           "-p", "topics:=['/bench']"], domain.id, log_dir,
                      f"rec_{int(rate)}")
    try:
        wait_until(lambda: "recording to" in rec.output, 30.0)
        out = subprocess.run([sys.executable, "-c", SENDER, str(rate), str(seconds)],
                             env=ros_env(domain.id, log_dir), capture_output=True, text=True,
                             timeout=seconds + 60)
        sent, elapsed = out.stdout.split()
        wait_until(lambda: False, DRAIN_S)  # the recorder's queue may still hold a backlog
        rec.stop(signal.SIGINT)
        recorded = BagReader(bag).topics()["/bench"].count
        return int(sent), recorded, float(elapsed)
    finally:
        rec.stop()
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
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rates", default="1000,5000,10000,20000")
    args = parser.parse_args()
    log_dir = Path(tempfile.mkdtemp(prefix="crawler_bench_rec_"))
    os.environ.setdefault("ROS_LOG_DIR", str(log_dir))
    ours, plain = write_only(200_000, log_dir)
    print(f"write-only, 200k messages: BagWriter {ours:,.0f} msg/s, plain mcap writer "
          f"{plain:,.0f} msg/s, ratio {plain / ours:.2f}x (target <= 2x)")
    r_ours, r_plain, n = read_only(log_dir)
    print(f"read-only, {n // 1000}k messages: BagReader (bounded, CRC-checked) {r_ours:,.0f} "
          f"msg/s, mcap's reader {r_plain:,.0f} msg/s, ratio {r_plain / r_ours:.2f}x")
    print(f"{'offered msg/s':>14}{'sent':>10}{'recorded':>10}{'lost':>8}{'achieved msg/s':>16}")
    for rate in (float(r) for r in args.rates.split(",")):
        sent, recorded, elapsed = loss(rate, args.seconds, log_dir)
        print(f"{rate:>14,.0f}{sent:>10}{recorded:>10}{sent - recorded:>8}"
              f"{sent / max(elapsed, 1e-9):>16,.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
