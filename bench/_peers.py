"""The bare rclpy peers of bench.node, the baselines it measures the simulator against:

- ``relay RATE``: a timer at RATE Hz republishes the last command on actuation/eps_rate as
  the velocity of state/segments, the least any Python node that ticks can do (latency);
- ``echo``: ``ping`` back as ``pong``, the ceiling of any Python request-answer handshake
  (lock-step).

Run by path, ``python bench/_peers.py relay 1000`` (bench.node starts them).
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


def relay(node: Node, rate: float) -> None:
    """Republish the last command at ``rate`` Hz."""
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
    node.create_timer(1.0 / rate, tick)


def echo(node: Node) -> None:
    """Answer every ``ping`` with the same message on ``pong``."""
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64MultiArray, "pong", qos)
    node.create_subscription(Float64MultiArray, "ping", pub.publish, qos)


def main() -> None:
    """Run the peer the command line names until interrupted."""
    rclpy.init()
    node = rclpy.create_node(f"bench_{sys.argv[1]}")
    if sys.argv[1] == "relay":
        relay(node, float(sys.argv[2]))
    else:
        echo(node)
    try:
        rclpy.spin(node)
    except BaseException:  # noqa: BLE001 - SIGINT/SIGTERM from bench.node: just end
        pass


if __name__ == "__main__":
    main()
