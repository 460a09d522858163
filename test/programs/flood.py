"""A flood of commands from another process (test_reliability): COUNT commands on
actuation/eps_rate within SECONDS, a third of them invalid, once the simulator has matched;
prints ``sent N`` once every one is delivered (or 20 s). Run by path:
``python test/programs/flood.py COUNT SECONDS``."""

from __future__ import annotations

import math
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

BAD = [[math.nan, 0.0], [1.0], [0.0, 50.0], [math.inf, 1.0], [1.0, 2.0, 3.0]]


def main() -> None:
    """Flood, then report."""
    count, seconds = int(sys.argv[1]), float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("flooder")
    pub = node.create_publisher(Float64MultiArray, "actuation/eps_rate",
                                QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    stop = time.monotonic() + seconds
    k = 0
    while k < count and time.monotonic() < stop:  # bounded in count and in time
        pub.publish(Float64MultiArray(data=BAD[k % 5] if k % 3 == 2 else
                                      [0.001 * (k % 7), -0.5]))
        k += 1
    # every message delivered (or 20 s) before the publisher goes: a loaded machine lags
    pub.wait_for_all_acked(Duration(seconds=20))
    print(f"sent {k}", flush=True)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
