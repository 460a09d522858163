"""The lock-step baseline of bench.node: a bare rclpy echo (``ping`` back as ``pong``), the
ceiling of any Python request-answer handshake. Run: ``python bench/_echo.py`` (started by
bench.node)."""

from __future__ import annotations

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray


def main() -> None:
    """Echo until interrupted."""
    rclpy.init()
    node = rclpy.create_node("bench_echo")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64MultiArray, "pong", qos)
    node.create_subscription(Float64MultiArray, "ping", pub.publish, qos)
    try:
        rclpy.spin(node)
    except BaseException:  # noqa: BLE001 - SIGINT/SIGTERM from bench.node: just end
        pass


if __name__ == "__main__":
    main()
