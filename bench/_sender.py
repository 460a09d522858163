"""The sender of bench.recorder: JointState messages on /bench at RATE msg/s for SECONDS,
once a subscriber has matched; prints ``SENT ELAPSED`` once every message is acknowledged
(or 20 s). Its history is 10k deep: a keep-last writer overwrites what a briefly lagging
reader has not acknowledged (measured: with depth 1000, 0.03% lost at 10k msg/s).
Run: ``python bench/_sender.py RATE SECONDS`` (started by bench.recorder)."""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState


def main() -> int:
    """Send, then report what was sent; exit 1 if no subscriber matched within 20 s."""
    rate, seconds = float(sys.argv[1]), float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("bench_sender")
    pub = node.create_publisher(JointState, "/bench",
                                QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    data = serialize_message(JointState(name=["leg_1", "leg_2", "leg_3"],
                                        position=[0.0, 1.0, 2.0], velocity=[0.0] * 3,
                                        effort=[0.0] * 3))
    deadline = time.monotonic() + 20.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    if pub.get_subscription_count() == 0:
        print("no subscriber matched /bench within 20 s", file=sys.stderr)
        return 1
    sent, t0 = 0, time.monotonic()
    batch = max(1, int(rate / 1000))
    while (now := time.monotonic() - t0) < seconds:  # bounded in time
        due = int(now * rate)
        while sent < due:
            for _ in range(min(batch, due - sent)):
                pub.publish(data)
                sent += 1
        time.sleep(0.0005)
    elapsed = time.monotonic() - t0
    pub.wait_for_all_acked(Duration(seconds=20))  # a lagging reader gets everything
    print(sent, elapsed, flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
