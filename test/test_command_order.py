"""``crawler_sim`` over real DDS, from another process: the latest command to *arrive* wins
across the three command topics, and a lock-step run does not start on a /clock subscriber
that is not its controller."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from ros_helpers import Client, wait_until  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from crawler_ros.timebase import stamp_ns  # noqa: E402

ROUNDS = 8


def _after(client: Client, topic: str, count: int, more: int, timeout: float = 30.0) -> bool:
    """Wait until ``more`` messages beyond ``count`` arrived on ``topic``."""
    return wait_until(lambda: client.count(topic) >= count + more, timeout)


@pytest.mark.parametrize("mode", ["wall", "sim"])
def test_a_rate_sent_right_after_a_target_wins(client, launch, mode: str) -> None:
    states = client.subscribe(JointState, "state/segments")
    rate = client.publisher(Float64MultiArray, "actuation/eps_rate")
    target = client.publisher(Float64MultiArray, "actuation/eps")
    launch("crawler_sim", "--ros-args", "-p", f"clock_mode:={mode}", "-p", "rate:=50.0",
           "-p", "command_timeout:=0.0", "-p", "eps_rate_limit:=1.0")
    assert wait_until(lambda: rate.get_subscription_count() > 0
                      and target.get_subscription_count() > 0 and len(states) > 2, 30.0)
    for r in range(ROUNDS):
        want = (0.01 * (r + 1), -0.02 * (r + 1))
        # a target far away (it would move eps at +-eps_rate_limit = 1/s), then at once a rate
        target.publish(Float64MultiArray(data=[5.0 + r, -5.0 - r]))
        rate.publish(Float64MultiArray(data=list(want)))
        seen = client.count("state/segments")
        assert wait_until(lambda want=want, seen=seen: tuple(
            client.last("state/segments").velocity) == want
            and client.count("state/segments") > seen, 30.0), (
            r, client.last("state/segments").velocity)
        # and it stays: nothing that arrived before it takes over afterwards
        count = client.count("state/segments")
        assert _after(client, "state/segments", count, 3)
        assert tuple(client.last("state/segments").velocity) == want


def test_a_rate_after_a_target_flood_wins_and_a_target_after_a_rate_too(client,
                                                                        launch) -> None:
    client.subscribe(JointState, "state/segments")
    rate = client.publisher(Float64MultiArray, "actuation/eps_rate")
    target = client.publisher(Float64MultiArray, "actuation/eps")
    launch("crawler_sim", "--ros-args", "-p", "clock_mode:=wall", "-p", "rate:=50.0",
           "-p", "command_timeout:=0.0", "-p", "eps_rate_limit:=1.0")
    assert wait_until(lambda: rate.get_subscription_count() > 0
                      and target.get_subscription_count() > 0
                      and client.count("state/segments") > 2, 30.0)
    # Arrival at the simulator decides, and DDS orders the samples of one writer only: a
    # burst can overflow a socket buffer and be repaired after the rate sent behind it (seen
    # at load), so the rate goes once the burst is acknowledged, received with its stamps
    # (within a Fast DDS heartbeat period, up to about 3 s).
    for r in range(3):
        for k in range(50):  # a burst: more than the command queue holds
            target.publish(Float64MultiArray(data=[0.5 + 0.01 * k, -0.5]))
        assert target.wait_for_all_acked(Duration(seconds=30))
        want = (0.03 * (r + 1), 0.0)
        rate.publish(Float64MultiArray(data=list(want)))
        assert wait_until(lambda want=want: tuple(client.last("state/segments").velocity)
                          == want, 30.0), (r, client.last("state/segments").velocity)
        count = client.count("state/segments")
        assert _after(client, "state/segments", count, 3)
        assert tuple(client.last("state/segments").velocity) == want
    # the other way round: a rate, then a target at once: the target wins (eps moves to it)
    rate.publish(Float64MultiArray(data=[0.5, 0.5]))
    target.publish(Float64MultiArray(data=[0.0, 0.0]))
    # (eps arrives by rates summed over ticks: at the target to rounding, then it holds)
    def at_target() -> bool:
        last = client.last("state/segments")
        return (list(last.velocity) == [0.0, 0.0]
                and list(last.position) == pytest.approx([0.0, 0.0], abs=1e-12))

    assert wait_until(at_target, 30.0), client.last("state/segments")
    count = client.count("state/segments")
    assert _after(client, "state/segments", count, 3)
    assert at_target()


def test_lockstep_waits_for_a_node_that_listens_and_commands(domain: int, launch) -> None:
    """A recorder's /clock subscription and a publisher on a command topic that does not
    listen to /clock are no controller: the run waits (before: it started, and the late
    controller's first /clock could be lost, a lockstep_timeout at the start). Once one node
    does both, it runs without a single timeout."""
    listener = Client(domain, "recorder_like")
    commander = Client(domain, "commander")
    controller: Client | None = None
    try:
        clocks = listener.subscribe(Clock, "/clock")
        diagnostics = listener.subscribe(DiagnosticArray, "/diagnostics")
        pub = commander.publisher(Float64MultiArray, "actuation/eps_rate")
        node = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=lockstep", "-p",
                      "rate:=20.0", "-p", "real_time_factor:=0.0", "-p",
                      "lockstep_timeout:=30.0", "-p", "command_timeout:=0.0")
        assert wait_until(lambda: listener.matched("/clock") and
                          pub.get_subscription_count() > 0, 30.0)
        seen = len(diagnostics)
        assert wait_until(lambda: len(diagnostics) >= seen + 2, 30.0)  # 2 s of status
        states = [v.value for s in diagnostics[-1].status for v in s.values
                  if v.key == "state"]
        assert states == ["waiting for the start"] and not clocks

        controller = Client(domain, "controller")
        answers = controller.publisher(Float64MultiArray, "actuation/eps_rate")
        got: list[int] = []

        def answer(msg: Clock) -> None:
            # as crawler_gait does: the first answer waits (bounded) until its publisher has
            # matched the simulator, else DDS drops it on a machine slow to discover
            if not got:
                wait_until(lambda: answers.get_subscription_count() > 0, 30.0)
            got.append(stamp_ns(msg.clock))
            answers.publish(Float64MultiArray(data=[0.1, 0.0]))

        controller.subscribe(Clock, "/clock", callback=answer)
        assert wait_until(lambda: len(got) >= 40, 60.0), got[-3:]
        assert got[:40] == [k * 50_000_000 for k in range(40)]
        assert "no command within" not in node.output
    finally:
        for c in (listener, commander, controller):
            if c is not None:
                c.close()
