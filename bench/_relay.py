"""The latency baseline of bench.node: a bare rclpy relay, the least any Python node that
ticks can do. A timer at RATE Hz republishes the last command on actuation/eps_rate as the
velocity of state/segments. Run: ``python bench/_relay.py RATE`` (started by bench.node)."""

from __future__ import annotations

import sys

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


def main() -> None:
    """Relay until interrupted."""
    rclpy.init()
    node = rclpy.create_node("bench_relay")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, "state/segments", qos)
    last = [0.0, 0.0]

    def on_command(msg: Float64MultiArray) -> None:
        last[:] = msg.data

    def tick() -> None:
        out = JointState(name=["segment_1", "segment_2"], position=[0.0, 0.0],
                         velocity=list(last), effort=[0.0, 0.0])
        out.header.stamp = node.get_clock().now().to_msg()
        pub.publish(out)

    node.create_subscription(Float64MultiArray, "actuation/eps_rate", on_command, qos)
    node.create_timer(1.0 / float(sys.argv[1]), tick)
    try:
        rclpy.spin(node)
    except BaseException:  # noqa: BLE001 - SIGINT/SIGTERM from bench.node: just end
        pass


if __name__ == "__main__":
    main()
