"""Position and trajectory commands to ``crawler_sim`` over real DDS (issue 14)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("trajectory_msgs")

from builtin_interfaces.msg import Duration, Time  # noqa: E402
from ros_helpers import simulate_json, wait_until  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from crawler_ros.timebase import stamp_ns  # noqa: E402

RATE = 50.0
DT_NS = 20_000_000
END_K = 60  # ticks of the run: 1.2 s


def trajectory(at_ns: int, names: list[str], points: list[tuple[float, list[float]]],
               velocities: list[list[float]] | None = None) -> JointTrajectory:
    msg = JointTrajectory()
    msg.header.stamp = Time(sec=at_ns // 10**9, nanosec=at_ns % 10**9)
    msg.joint_names = names
    for k, (t, pos) in enumerate(points):
        ns = round(t * 1e9)
        p = JointTrajectoryPoint(positions=pos,
                                 time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9))
        if velocities is not None:
            p.velocities = velocities[k]
        msg.points.append(p)
    return msg


def expected_eps(t: float) -> list[float]:
    """By hand: the target (0.3, -0.2) at 1/s until 0.4 s; then the trajectory through
    (0.6 s: 0.1, -0.2) and (1.0 s: 0.5, 0.1); then held."""
    if t <= 0.4:
        return [min(t, 0.3), -min(t, 0.2)]
    if t <= 0.6:
        return [0.3 - (t - 0.4), -0.2]
    if t <= 1.0:
        return [0.1 + (t - 0.6), -0.2 + 0.75 * (t - 0.6)]
    return [0.5, 0.1]


def offline(tmp_path: Path) -> dict:
    """``crawler-ros simulate`` of the same commands as a schedule."""
    return simulate_json([
        {"targets": [0.3, -0.2], "eps_rate_limit": 1.0, "duration": 0.4},
        {"trajectory": {"points": [
            {"time_from_start": 0.2, "positions": [0.1, -0.2]},
            {"time_from_start": 0.6, "positions": [0.5, 0.1]}]}},
        {"duration": 0.2, "eps_rate": [0.0, 0.0]}], tmp_path / "commands.yaml")


class Controller:
    """Answers every /clock tick: a target, then a trajectory (sent again each tick, with
    its absolute stamp), then zero rates: an answer on any command topic counts."""

    def __init__(self, client) -> None:
        self.rate = client.publisher(Float64MultiArray, "actuation/eps_rate")
        self.target = client.publisher(Float64MultiArray, "actuation/eps")
        self.traj = client.publisher(JointTrajectory, "actuation/joint_trajectory")
        self.path = trajectory(400_000_000, ["segment_2", "segment_1"],
                               [(0.2, [-0.2, 0.1]), (0.6, [0.1, 0.5])])
        client.subscribe(Clock, "/clock", callback=self.on_clock)

    def on_clock(self, msg: Clock) -> None:
        k = stamp_ns(msg.clock) // DT_NS
        pub, data = ((self.target, Float64MultiArray(data=[0.3, -0.2])) if k < 20 else
                     (self.traj, self.path) if k < 50 else
                     (self.rate, Float64MultiArray(data=[0.0, 0.0])))
        if k < END_K:
            wait_until(lambda: pub.get_subscription_count() > 0, 10.0)
            pub.publish(data)


def test_target_and_trajectory_in_lockstep_are_exact(client, launch, tmp_path: Path) -> None:
    segs = client.subscribe(JointState, "state/segments")
    legs = client.subscribe(JointState, "state/legs")
    Controller(client)
    sim = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=lockstep",
                 "-p", f"rate:={RATE}", "-p", "real_time_factor:=0.0",
                 "-p", "lockstep_timeout:=20.0", "-p", "eps_rate_limit:=1.0",
                 "-p", "start_paused:=true")
    assert wait_until(lambda: all(client.matched(t) for t in ("state/segments", "state/legs")),
                      30.0), sim.output
    from std_srvs.srv import SetBool

    assert client.call(SetBool, "/crawler_sim/pause", SetBool.Request(data=False)).success
    end = END_K * DT_NS
    assert wait_until(lambda: any(stamp_ns(m.header.stamp) == end for m in list(segs))
                      and any(stamp_ns(m.header.stamp) == end for m in list(legs)), 60.0), \
        sim.output
    by_stamp = {stamp_ns(m.header.stamp): list(m.position) for m in list(segs)}
    assert sorted(by_stamp) == [k * DT_NS for k in range(END_K + 1)]
    for t_ns, eps in by_stamp.items():
        assert eps == pytest.approx(expected_eps(t_ns * 1e-9), abs=1e-12), t_ns
    want = offline(tmp_path)
    final = next(m for m in list(legs) if stamp_ns(m.header.stamp) == end)
    final_seg = next(m for m in list(segs) if stamp_ns(m.header.stamp) == end)
    assert list(final.position) == pytest.approx(want["legs"], abs=1e-12)
    assert list(final_seg.position) == pytest.approx(want["eps"], abs=1e-12)
    assert list(final_seg.effort) == pytest.approx(want["tension"], abs=1e-12)
    assert "rejected" not in sim.output and "no command within" not in sim.output


def _negative_time() -> JointTrajectory:
    msg = trajectory(0, ["segment_1"], [(0.1, [0.1])])
    msg.points[0].time_from_start = Duration(sec=-1, nanosec=0)
    return msg


BAD = [  # (topic, message, reason)
    ("actuation/eps", Float64MultiArray(data=[0.1]), "eps: expected 2 values, got 1"),
    ("actuation/eps", Float64MultiArray(data=[math.nan, 0.0]), "eps[0]: must be finite"),
    ("actuation/joint_trajectory", trajectory(0, ["segment_9"], [(0.1, [0.1])]),
     "unknown joint 'segment_9'"),
    ("actuation/joint_trajectory", trajectory(0, ["segment_1"], [(0.2, [0.1]), (0.1, [0.2])]),
     "times must increase"),
    ("actuation/joint_trajectory", _negative_time(), "time_from_start: negative"),
    ("actuation/joint_trajectory", trajectory(0, ["segment_1"], [(0.1, [math.nan])]),
     "must be finite"),
    ("actuation/joint_trajectory", trajectory(0, ["segment_1"], [(0.001, [1.0])]),
     "> max_rate 10"),
    ("actuation/joint_trajectory",
     trajectory(0, ["segment_1"], [(0.1, [0.1])], velocities=[[3.0]]), "is not the slope"),
    ("actuation/joint_trajectory", trajectory(0, ["segment_1"], []), "no points"),
    ("actuation/joint_trajectory", trajectory(0, ["segment_1"], [
        (0.001 * (k + 1), [0.0]) for k in range(50_000)]), "larger than the limit"),
]


def test_bad_position_commands_are_rejected_and_node_stays_up(client, launch) -> None:
    segs = client.subscribe(JointState, "state/segments")
    rejected = client.subscribe(String, "/crawler_sim/rejected")
    sim = launch("crawler_sim", "--ros-args", "-p", "max_eps_rate:=10.0",
                 "-p", "command_timeout:=0.0", "-p", "eps_rate_limit:=2.0")
    pubs = {t: client.publisher(JointTrajectory if "trajectory" in t else Float64MultiArray, t)
            for t in ("actuation/eps", "actuation/joint_trajectory")}
    assert wait_until(lambda: len(segs) > 2 and all(p.get_subscription_count() for p in
                                                    pubs.values()), 30.0), sim.output
    for k, (topic, msg, reason) in enumerate(BAD):
        pubs[topic].publish(msg)
        assert wait_until(lambda k=k: len(rejected) == k + 1, 10.0), (reason, sim.output)
        assert reason in rejected[-1].data, (reason, rejected[-1].data)
    assert sim.alive() and "Traceback" not in sim.output
    pubs["actuation/eps"].publish(Float64MultiArray(data=[0.2, -0.1]))  # still obeys
    assert wait_until(lambda: list(segs[-1].position) == pytest.approx([0.2, -0.1],
                                                                      abs=1e-12), 10.0)
    from diagnostic_msgs.msg import DiagnosticArray

    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    assert wait_until(lambda: len(diags) > 0, 10.0)
    values = {kv.key: kv.value for kv in diags[-1].status[0].values}
    assert values["commands_rejected"] == str(len(BAD)) and values["command"] == "target"
    assert "larger than the limit" in values["last_rejection"]
