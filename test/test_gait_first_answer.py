"""The gait's first answer waits for the simulator's subscription without blocking its
executor (it was a loop of sleeps inside the /clock callback, up to 5 s in which nothing
else of the process ran: in the demo, the simulator and the recorder on the same executor).

Real rclpy and DDS, in this process: the gait and a peer node on one executor that the test
spins, so that what the executor does while the answer is held is seen directly.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import pytest

pytest.importorskip("rclpy")

import rclpy  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from rcl_interfaces.srv import GetParameters  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from crawler_ros.nodes import gait_node, qos  # noqa: E402


@pytest.fixture
def context(domain: int) -> Iterator[Context]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def spin_until(executor: SingleThreadedExecutor, done: Callable[[], bool],
               timeout: float = 30.0) -> bool:
    """Spin in slices until ``done()`` or ``timeout`` seconds (bounded)."""
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    return done()


def test_the_held_first_answer_leaves_the_executor_free(context: Context,
                                                        monkeypatch) -> None:
    # long enough that only a held answer, never the bound, can explain what follows
    monkeypatch.setattr(gait_node, "FIRST_ANSWER_WAIT_S", 300.0)
    gait = gait_node.CrawlerGaitNode(context=context, parameter_overrides=[
        Parameter("use_sim_time", value=True), Parameter("segments", value=2)])
    peer = rclpy.create_node("peer", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(gait)
    executor.add_node(peer)
    try:
        clock = peer.create_publisher(Clock, "/clock", qos.CLOCK)
        assert spin_until(executor, lambda: clock.get_subscription_count() >= 1)
        clock.publish(Clock(clock=Time(sec=0)))
        assert spin_until(executor, lambda: gait.held is not None)  # no simulator yet
        # meanwhile the executor answers the gait's services
        client = peer.create_client(GetParameters, "/crawler_gait/get_parameters")
        assert spin_until(executor, client.service_is_ready)
        future = client.call_async(GetParameters.Request(names=["periods"]))
        assert spin_until(executor, future.done)
        assert future.result().values[0].integer_value == 0
        assert gait.held == 0 and gait.commands == 0  # still held, nothing lost
        # the simulator's subscription matches: the held answer goes out to it
        got: list[Float64MultiArray] = []
        peer.create_subscription(Float64MultiArray, "actuation/eps_rate", got.append,
                                 qos.COMMANDS)
        assert spin_until(executor, lambda: bool(got))
        assert gait.start_ns == 0 and gait.held is None and gait.hold_timer is None
        assert gait.commands == 1 and len(got[0].data) == 2
    finally:
        executor.shutdown()
        gait.destroy_node()
        peer.destroy_node()
