"""crawler_sim's standard interfaces over real DDS, ``crawler_sim`` in a subprocess and this
process as the client: simulation_interfaces (every service, the action, every code),
FollowJointTrajectory (eps at every tick, codes, tolerances, preemption, cancel), the
topic_based_ros2_control contract, robot_description and /tf, and a recorded run with resets,
steps and goals that ``crawler-ros resim`` reproduces exactly."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
if not os.environ.get("CRAWLER_ROS_REQUIRE_INTERFACES"):
    pytest.importorskip("simulation_interfaces", reason="crawler-ros build-interfaces")
    pytest.importorskip("control_msgs", reason="crawler-ros build-interfaces")
    pytest.importorskip("tf2_msgs", reason="crawler-ros build-interfaces")

from action_msgs.msg import GoalStatus  # noqa: E402
from builtin_interfaces.msg import Duration  # noqa: E402
from control_msgs.action import FollowJointTrajectory  # noqa: E402
from control_msgs.msg import JointTolerance  # noqa: E402
from reference import interpolation  # noqa: E402
from ros_helpers import BIN, header_ns, wait_until  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from simulation_interfaces.action import SimulateSteps  # noqa: E402
from simulation_interfaces.msg import Result, SimulationState, SimulatorFeatures  # noqa: E402
from simulation_interfaces.srv import (  # noqa: E402
    GetSimulationState,
    GetSimulatorFeatures,
    ResetSimulation,
    SetSimulationState,
    StepSimulation,
)
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402
from trajectory_msgs.msg import JointTrajectoryPoint  # noqa: E402

from crawler_ros.model import Crawler, CrawlerParams  # noqa: E402
from crawler_ros.sim import control as control_codes  # noqa: E402
from crawler_ros.timebase import stamp_ns  # noqa: E402

PARAMS = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
SIM = "/crawler_sim"


def set_state(client, state: int) -> Result:
    req = SetSimulationState.Request(state=SimulationState(state=state))
    return client.call(SetSimulationState, f"{SIM}/set_simulation_state", req).result


def get_state(client) -> int:
    return client.call(GetSimulationState, f"{SIM}/get_simulation_state",
                       GetSimulationState.Request()).state.state


def step(client, steps: int) -> Result:
    return client.call(StepSimulation, f"{SIM}/step_simulation",
                       StepSimulation.Request(steps=steps), timeout=60.0).result


def reset(client, scope: int) -> Result:
    return client.call(ResetSimulation, f"{SIM}/reset_simulation",
                       ResetSimulation.Request(scope=scope)).result


def start(client, launch, *params: str):
    """crawler_sim with ``params`` and this client subscribed to its state; returns (node,
    legs, segments, clock) once the client's subscriptions are matched."""
    legs = client.subscribe(JointState, "state/legs")
    segs = client.subscribe(JointState, "state/segments")
    clock = client.subscribe(Clock, "/clock")
    node = launch("crawler_sim", "--ros-args", *[x for p in params for x in ("-p", p)])
    client.call(GetSimulationState, f"{SIM}/get_simulation_state",
                GetSimulationState.Request(), timeout=30.0)
    assert wait_until(lambda: client.matched("state/legs") and client.matched("state/segments"),
                      20.0), node.output
    return node, legs, segs, clock


def trajectory_goal(names: list[str], points: list[tuple[float, list[float]]],
                    stamp_ns: int = 0) -> FollowJointTrajectory.Goal:
    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = names
    goal.trajectory.header.stamp.sec, goal.trajectory.header.stamp.nanosec = divmod(
        stamp_ns, 1_000_000_000)
    for t, pos in points:
        ns = round(t * 1e9)
        goal.trajectory.points.append(JointTrajectoryPoint(
            positions=pos, time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9)))
    return goal


# -- simulation_interfaces ---------------------------------------------------------------------

def test_features_states_transitions_and_codes(client, launch) -> None:
    node, legs, _segs, _clock = start(client, launch, "clock_mode:=sim", "rate:=50.0",
                                      "start_paused:=true", "command_timeout:=0.0")
    res = client.call(GetSimulatorFeatures, f"{SIM}/get_simulator_features",
                      GetSimulatorFeatures.Request())
    f = SimulatorFeatures
    assert sorted(res.features.features) == sorted([
        f.SIMULATION_RESET, f.SIMULATION_RESET_TIME, f.SIMULATION_RESET_STATE,
        f.SIMULATION_STATE_GETTING, f.SIMULATION_STATE_SETTING, f.SIMULATION_STATE_PAUSE,
        f.STEP_SIMULATION_SINGLE, f.STEP_SIMULATION_MULTIPLE, f.STEP_SIMULATION_ACTION])
    assert list(res.features.spawn_formats) == []
    s, r = SimulationState, SetSimulationState.Response
    assert get_state(client) == s.STATE_STOPPED  # start_paused: nothing happened yet
    assert set_state(client, s.STATE_PAUSED).result == r.INCORRECT_TRANSITION
    assert step(client, 3).result == Result.RESULT_OK
    assert get_state(client) == s.STATE_PAUSED
    assert set_state(client, s.STATE_PAUSED).result == r.ALREADY_IN_TARGET_STATE
    assert set_state(client, s.STATE_PLAYING).result == Result.RESULT_OK
    assert set_state(client, s.STATE_PLAYING).result == r.ALREADY_IN_TARGET_STATE
    assert get_state(client) == s.STATE_PLAYING
    playing = step(client, 2)
    assert playing.result == Result.RESULT_OPERATION_FAILED and "not paused" in \
        playing.error_message
    handle = client.send_goal(SimulateSteps, f"{SIM}/simulate_steps", SimulateSteps.Goal(steps=2))
    done = client.result(handle)
    assert done.status == GoalStatus.STATUS_ABORTED
    assert done.result.result.result == Result.RESULT_OPERATION_FAILED
    for scope in (ResetSimulation.Request.SCOPE_SPAWNED, 8):
        assert reset(client, scope).result == Result.RESULT_FEATURE_UNSUPPORTED
    assert set_state(client, s.STATE_NO_WORLD).result == Result.RESULT_FEATURE_UNSUPPORTED
    assert set_state(client, s.STATE_STOPPED).result == Result.RESULT_OK
    assert get_state(client) == s.STATE_STOPPED
    assert set_state(client, s.STATE_STOPPED).result == r.ALREADY_IN_TARGET_STATE
    assert wait_until(lambda: header_ns(legs[-1]) == 0
                      and list(legs[-1].position) == [0.0, 1.0, 2.0], 10.0)
    assert client.call(SetBool, f"{SIM}/pause", SetBool.Request(data=True)).success  # old door
    assert set_state(client, s.STATE_QUITTING).result == Result.RESULT_OK
    assert node.proc.wait(20) == 0, node.output
    assert "Traceback" not in node.output and "standard interfaces not installed" not in \
        node.output


class Answering:
    """A lock-step controller: answers /clock t with the rate for t (a sequence per tick)."""

    def __init__(self, client, period_ns: int, rates: list[tuple[float, float]]) -> None:
        self.pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
        self.period_ns, self.rates = period_ns, rates
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        client.node.create_subscription(Clock, "/clock", self.on_clock, QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE))

    def on_clock(self, msg: Clock) -> None:
        k = stamp_ns(msg.clock) // self.period_ns
        wait_until(lambda: self.pub.get_subscription_count() > 0, 10.0)
        self.pub.publish(Float64MultiArray(data=list(self.rates[k % len(self.rates)])))


@pytest.mark.parametrize("mode", ["sim", "lockstep", "wall"])
def test_step_k_makes_exactly_k_ticks(client, launch, mode: str) -> None:
    rate, k = 50.0, 37
    period = round(1e9 / rate)
    rates = [(0.0, -1.0), (0.5, 0.0), (-0.25, 1.0)]
    if mode == "lockstep":
        Answering(client, period, rates)
    else:
        pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
    node, legs, segs, clock = start(client, launch, f"clock_mode:={mode}", f"rate:={rate}",
                                    "start_paused:=true", "command_timeout:=0.0",
                                    "lockstep_timeout:=20.0")
    if mode != "lockstep":
        assert wait_until(lambda: pub.get_subscription_count() > 0, 10.0)
        pub.publish(Float64MultiArray(data=[0.0, -1.0]))
    assert not legs  # start_paused: nothing published before a step
    assert step(client, k).result == Result.RESULT_OK
    assert wait_until(lambda: len(legs) >= k and len(segs) >= k, 20.0)
    stamps = [header_ns(m) for m in list(legs)]
    first = stamps[0]
    assert stamps == [first + i * period for i in range(k)], stamps
    if mode != "wall":
        assert first == period
        assert wait_until(lambda: len(clock) >= k, 10.0)
        assert [stamp_ns(m.clock) for m in list(clock)] == stamps  # k /clock, one per tick
    assert get_state(client) == SimulationState.STATE_PAUSED
    assert step(client, 1).result == Result.RESULT_OK  # nothing ticked in between
    assert wait_until(lambda: len(legs) == k + 1, 10.0)
    assert header_ns(legs[-1]) == first + k * period
    if mode == "lockstep":  # each step took the controller's answer to the last /clock
        c = Crawler(PARAMS)
        c.advance((0.0, 0.0), period * 1e-9)  # tick 1: no /clock asked yet, zero rates
        for i in range(1, k + 1):
            c.advance(rates[i % len(rates)], period * 1e-9)
        assert list(legs[-1].position) == pytest.approx(c.legs, abs=1e-12)
    assert node.alive() and "Traceback" not in node.output


def test_simulate_steps_feedback_and_cancel_at_a_tick(client, launch) -> None:
    period = 1_000_000
    node, legs, _segs, _clock = start(client, launch, "clock_mode:=sim", "rate:=1000.0",
                                      "start_paused:=true", "real_time_factor:=0.0")
    # rclpy's ActionClient drops feedback that comes after the goal's end status: read the
    # feedback topic itself, as a recorder would
    raw = client.subscribe(SimulateSteps.Impl.FeedbackMessage,
                           f"{SIM}/simulate_steps/_action/feedback", depth=10_000)
    assert wait_until(lambda: client.matched(f"{SIM}/simulate_steps/_action/feedback"), 20.0)
    handle = client.send_goal(SimulateSteps, f"{SIM}/simulate_steps",
                              SimulateSteps.Goal(steps=50))
    assert handle.accepted
    done = client.result(handle)
    assert done.status == GoalStatus.STATUS_SUCCEEDED
    assert done.result.result.result == Result.RESULT_OK
    assert wait_until(lambda: len(raw) == 50, 10.0)
    assert {bytes(m.goal_id.uuid) for m in raw} == {bytes(handle.goal_id.uuid)}
    assert [(m.feedback.completed_steps, m.feedback.remaining_steps) for m in raw] == [
        (i, 50 - i) for i in range(1, 51)]
    assert wait_until(lambda: len(legs) == 50, 10.0)
    fb2: list = []
    big = 10_000_000
    handle = client.send_goal(SimulateSteps, f"{SIM}/simulate_steps",
                              SimulateSteps.Goal(steps=big), fb2)
    assert wait_until(lambda: len(fb2) > 0, 20.0)
    handle.cancel_goal_async()
    done = client.result(handle)
    assert done.status == GoalStatus.STATUS_CANCELED
    text = done.result.result.error_message
    assert text.startswith("canceled after ") and text.endswith(f" of {big} steps"), text
    made = int(text.split()[2])
    assert 0 < made < big
    assert step(client, 1).result == Result.RESULT_OK  # stopped exactly at a tick boundary
    # the state of the one step after the cancel is stamped at tick 50 + made + 1 (the ticks
    # ran as fast as they could: a loaded reader may have missed some of the states between)
    want = (50 + made + 1) * period
    assert wait_until(lambda: bool(legs) and header_ns(legs[-1]) == want, 20.0), \
        (header_ns(legs[-1]) if legs else None, want)
    assert node.alive()


@pytest.mark.parametrize("mode", ["sim", "lockstep"])
def test_reset_scopes(client, launch, mode: str) -> None:
    rate = 50.0
    period = round(1e9 / rate)
    if mode == "lockstep":
        Answering(client, period, [(0.0, -4.0)])
    else:
        pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
    node, legs, segs, clock = start(client, launch, f"clock_mode:={mode}", f"rate:={rate}",
                                    "start_paused:=true", "command_timeout:=0.0",
                                    "initial_eps:=[0.1,-0.1]", "lockstep_timeout:=20.0")
    initial = Crawler(PARAMS, [0.1, -0.1])
    if mode == "sim":
        assert wait_until(lambda: pub.get_subscription_count() > 0, 10.0)
        pub.publish(Float64MultiArray(data=[0.0, -4.0]))
    def steps(k: int) -> int:
        """k steps, and every state message of them received; the count of legs messages."""
        before = len(legs)
        assert step(client, k).result == Result.RESULT_OK
        assert wait_until(lambda: len(legs) == before + k and len(segs) == before + k, 10.0)
        return before + k

    for _ in range(20):  # until the command is in force (bounded)
        steps(5)
        if list(segs[-1].velocity) == [0.0, -4.0]:
            break
    n = steps(20)
    assert list(legs[-1].position) != initial.legs
    stamp, moved = header_ns(legs[-1]), list(legs[-1].position)
    assert reset(client, ResetSimulation.Request.SCOPE_STATE).result == Result.RESULT_OK
    assert wait_until(lambda: len(legs) == n + 1 and len(segs) >= n + 1, 10.0)
    assert header_ns(legs[-1]) == stamp  # time goes on
    assert list(legs[-1].position) == initial.legs and list(segs[-1].position) == initial.eps
    assert list(segs[-1].effort) == initial.tension  # exactly the initial state
    c0 = len(clock)
    assert reset(client, ResetSimulation.Request.SCOPE_TIME).result == Result.RESULT_OK
    assert wait_until(lambda: len(legs) == n + 2, 10.0)
    assert header_ns(legs[-1]) == 0 and list(legs[-1].position) == initial.legs
    assert wait_until(lambda: len(clock) > c0 and stamp_ns(clock[-1].clock) == 0, 10.0)
    assert step(client, 2).result == Result.RESULT_OK
    assert wait_until(lambda: len(legs) == n + 4, 10.0)
    assert [header_ns(m) for m in list(legs)[-2:]] == [period, 2 * period]
    assert reset(client, ResetSimulation.Request.SCOPE_DEFAULT).result == Result.RESULT_OK
    assert wait_until(lambda: len(legs) == n + 5, 10.0)
    assert header_ns(legs[-1]) == 0 and list(legs[-1].position) == initial.legs
    assert get_state(client) == SimulationState.STATE_STOPPED
    assert moved != initial.legs and node.alive()


def test_reset_time_refused_in_wall_mode(client, launch) -> None:
    start(client, launch, "clock_mode:=wall")
    out = reset(client, ResetSimulation.Request.SCOPE_TIME)
    assert out.result == Result.RESULT_FEATURE_UNSUPPORTED and "system clock" in out.error_message
    assert reset(client, ResetSimulation.Request.SCOPE_ALL).result == Result.RESULT_OK
    features = client.call(GetSimulatorFeatures, f"{SIM}/get_simulator_features",
                           GetSimulatorFeatures.Request()).features.features
    assert SimulatorFeatures.SIMULATION_RESET_TIME not in list(features)


# -- FollowJointTrajectory ---------------------------------------------------------------------

FJT = f"{SIM}/follow_joint_trajectory"


def test_follow_joint_trajectory_exact_at_every_tick(client, launch) -> None:
    rate = 50.0
    period = round(1e9 / rate)
    node, _legs, segs, _clock = start(client, launch, "clock_mode:=sim", f"rate:={rate}",
                                      "start_paused:=true")
    assert step(client, 3).result == Result.RESULT_OK
    assert wait_until(lambda: len(segs) == 3, 10.0)
    origin, eps0 = header_ns(segs[-1]), list(segs[-1].position)
    # knots at 0.13 s and 0.31 s fall inside ticks; segment_2 is named first
    points = [(0.13, [0.2, -0.1]), (0.31, [0.0, 0.05])]
    topic = f"{FJT}/_action/feedback"  # all of it (the ActionClient drops what comes late)
    raw = client.subscribe(FollowJointTrajectory.Impl.FeedbackMessage, topic, depth=10_000)
    assert wait_until(lambda: client.matched(topic), 20.0)
    handle = client.send_goal(FollowJointTrajectory, FJT,
                              trajectory_goal(["segment_2", "segment_1"], points))
    assert handle.accepted
    assert step(client, 20).result == Result.RESULT_OK
    done = client.result(handle)
    assert done.status == GoalStatus.STATUS_SUCCEEDED, done.result.error_string
    assert done.result.error_code == FollowJointTrajectory.Result.SUCCESSFUL
    assert wait_until(lambda: len(segs) == 23, 10.0)
    knots = [(0.0, eps0), (0.13, [-0.1, 0.2]), (0.31, [0.05, 0.0])]
    ticks = [m for m in list(segs) if header_ns(m) > origin]
    assert len(ticks) == 20
    for m in ticks:
        want = interpolation((header_ns(m) - origin) * 1e-9, knots)
        assert list(m.position) == pytest.approx(want, abs=1e-12), header_ns(m)
    # feedback at every tick until the goal ended (the first tick at or after 0.31 s)
    assert wait_until(lambda: len(raw) == 16, 10.0)
    fb = [m.feedback for m in raw]
    by_stamp = {header_ns(m): m for m in ticks}
    for f in fb:
        s = header_ns(f)
        assert list(f.joint_names) == ["segment_1", "segment_2"]
        assert list(f.actual.positions) == list(by_stamp[s].position)
        assert max(map(abs, f.error.positions)) <= 1e-12
        assert f.desired.time_from_start.sec * 10**9 + f.desired.time_from_start.nanosec == \
            s - origin
    assert header_ns(fb[-1]) == origin + 16 * period
    assert node.alive()


def test_follow_joint_trajectory_codes(client, launch) -> None:
    R = FollowJointTrajectory.Result  # noqa: N806
    start(client, launch, "clock_mode:=sim", "rate:=50.0", "start_paused:=true",
          "max_eps_rate:=10.0")
    assert step(client, 5).result == Result.RESULT_OK  # now: t = 0.1 s
    cases = [
        (trajectory_goal(["segment_7"], [(0.1, [0.1])]), R.INVALID_JOINTS, "unknown joint"),
        (trajectory_goal([], [(0.1, [])]), R.INVALID_JOINTS, "no joint names"),
        (trajectory_goal(["segment_1"], []), R.INVALID_GOAL, "no points"),
        (trajectory_goal(["segment_1"], [(0.001, [1.0])]), R.INVALID_GOAL, "max_rate 10"),
        (trajectory_goal(["segment_1"], [(0.2, [0.1]), (0.1, [0.2])]), R.INVALID_GOAL,
         "times must increase"),
        (trajectory_goal(["segment_1"], [(0.01, [0.0])], stamp_ns=1), R.OLD_HEADER_TIMESTAMP,
         "before now"),
    ]
    for goal, code, text in cases:
        handle = client.send_goal(FollowJointTrajectory, FJT, goal)
        done = client.result(handle)
        assert done.status == GoalStatus.STATUS_ABORTED
        assert done.result.error_code == code and text in done.result.error_string, \
            done.result.error_string


def test_follow_joint_trajectory_tolerances_preemption_and_cancel(client, launch) -> None:
    R = FollowJointTrajectory.Result  # noqa: N806
    _node, _legs, segs, _clock = start(client, launch, "clock_mode:=sim", "rate:=50.0",
                                       "start_paused:=true", "command_timeout:=0.0")
    pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
    assert wait_until(lambda: pub.get_subscription_count() > 0, 10.0)

    def steps(k: int) -> int:
        """k steps, and every state message of them received; the count."""
        before = len(segs)
        assert step(client, k).result == Result.RESULT_OK
        assert wait_until(lambda: len(segs) == before + k, 10.0)
        return before + k

    def take_over() -> None:
        """A rate command on actuation/eps_rate, stepping until it is in force (bounded)."""
        pub.publish(Float64MultiArray(data=[0.0, 0.0]))
        for _ in range(20):
            steps(1)
            if list(segs[-1].velocity) == [0.0, 0.0]:
                return
        raise AssertionError("the rate command never took over")

    # path tolerance: eps stops under the rate command while the path goes on
    goal = trajectory_goal(["segment_1", "segment_2"], [(1.0, [0.5, 0.5])])
    goal.path_tolerance = [JointTolerance(name="segment_1", position=0.02)]
    handle = client.send_goal(FollowJointTrajectory, FJT, goal)
    steps(3)
    take_over()
    steps(10)
    done = client.result(handle)
    assert done.status == GoalStatus.STATUS_ABORTED
    assert done.result.error_code == R.PATH_TOLERANCE_VIOLATED
    assert "actuation/eps_rate took eps over" in done.result.error_string
    # goal tolerance within goal_time_tolerance: eps is stopped short of the last point
    goal = trajectory_goal(["segment_1"], [(0.2, [0.3])])
    goal.goal_tolerance = [JointTolerance(name="segment_1", position=0.001)]
    goal.goal_time_tolerance = Duration(sec=0, nanosec=100_000_000)
    handle = client.send_goal(FollowJointTrajectory, FJT, goal)
    take_over()
    steps(20)
    done = client.result(handle)
    assert done.result.error_code == R.GOAL_TOLERANCE_VIOLATED, done.result.error_string
    assert "goal_time_tolerance 0.1 s" in done.result.error_string
    # preemption, then cancel: eps holds
    first = client.send_goal(FollowJointTrajectory, FJT,
                             trajectory_goal(["segment_1"], [(2.0, [0.6])]))
    steps(2)
    second = client.send_goal(FollowJointTrajectory, FJT,
                              trajectory_goal(["segment_2"], [(2.0, [-0.6])]))
    old = client.result(first)
    assert old.status == GoalStatus.STATUS_ABORTED
    assert old.result.error_code == R.INVALID_GOAL and "preempted" in old.result.error_string
    n = steps(2)
    held = list(segs[-1].position)
    second.cancel_goal_async()
    canceled = client.result(second)
    assert canceled.status == GoalStatus.STATUS_CANCELED
    steps(5)
    assert held != [0.0, 0.0] and all(list(m.position) == held for m in list(segs)[n:])


# -- topic_based_ros2_control, robot_description, /tf ------------------------------------------

def test_topic_based_ros2_control_contract(client, launch) -> None:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

    got: list = []
    client.node.create_subscription(JointState, "/joint_states", got.append,
                                    qos_profile_sensor_data)  # as TopicBasedSystem reads
    cmd = client.node.create_publisher(JointState, "/joint_commands",
                                       QoSProfile(depth=1))  # as TopicBasedSystem writes
    rejected = client.subscribe(String, f"{SIM}/rejected")
    node, _legs, segs, _clock = start(client, launch, "clock_mode:=sim", "rate:=100.0",
                                      "eps_rate_limit:=2.0", "command_timeout:=0.0")
    assert wait_until(lambda: len(got) > 5, 20.0), node.output
    assert wait_until(lambda: cmd.get_subscription_count() > 0, 10.0)
    info = client.node.get_publishers_info_by_topic("/joint_states")
    assert [i.topic_type for i in info] == ["sensor_msgs/msg/JointState"]
    assert info[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert info[0].qos_profile.durability == DurabilityPolicy.VOLATILE
    m = got[-1]
    assert list(m.name) == ["segment_1", "segment_2"]
    cmd.publish(JointState(name=["segment_2", "segment_1"], position=[-0.1, 0.05]))
    assert wait_until(lambda: list(got[-1].position) == [0.05, -0.1], 20.0)  # at the limit
    seg_at = {header_ns(s): s for s in list(segs)}
    for js in list(got)[-20:]:
        if header_ns(js) in seg_at:
            assert list(js.position) == list(seg_at[header_ns(js)].position)
            assert list(js.velocity) == list(seg_at[header_ns(js)].velocity)
    cmd.publish(JointState(name=["segment_1"], velocity=[0.25]))  # velocities alone: rates
    assert wait_until(lambda: list(got[-1].velocity) == [0.25, 0.0], 20.0)
    cmd.publish(JointState(name=["segment_1"], position=[0.1], effort=[1.0]))
    assert wait_until(lambda: len(rejected) == 1, 10.0)
    assert "effort is not a command" in rejected[-1].data and node.alive()


def test_robot_description_and_tf(client, launch) -> None:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from urdf_parser_py.urdf import URDF

    legs = client.subscribe(JointState, "/robot3/state/legs")
    tf = client.subscribe(TFMessage, "/tf")
    node = launch("crawler_sim", "--ros-args", "-r", "__ns:=/robot3", "-p", "frame_id:=odom",
                  "-p", "rest_length:=[1.0,0.5]", "-p", "ros2_control:=true", "-p",
                  "max_eps_rate:=7.0")
    assert wait_until(lambda: len(legs) > 30 and len(tf) > 30, 30.0), node.output
    urdfs: list = []  # a late joiner gets the latched description
    client.node.create_subscription(String, "/robot3/robot_description", urdfs.append,
                                    QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                               durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert wait_until(lambda: len(urdfs) == 1, 10.0)
    model = URDF.from_xml_string(urdfs[0].data)
    assert model.get_root() == "odom"
    assert [link.name for link in model.links] == ["odom", "robot3/leg_1", "robot3/leg_2",
                                                   "robot3/leg_3"]
    joints = {j.name: j for j in model.joints}
    assert joints["robot3/leg_1_pose"].type == "floating"
    for name, parent, child, x in (("segment_1", "robot3/leg_1", "robot3/leg_2", 1.0),
                                   ("segment_2", "robot3/leg_2", "robot3/leg_3", 0.5)):
        j = joints[name]
        assert (j.type, j.parent, j.child) == ("prismatic", parent, child)
        assert list(j.origin.xyz) == [x, 0.0, 0.0] and j.limit.velocity == 7.0
    assert all(link.visuals for link in model.links[1:])
    assert "topic_based_ros2_control/TopicBasedSystem" in urdfs[0].data
    assert "<param name=\"joint_commands_topic\">/robot3/joint_commands</param>" in urdfs[0].data
    # /tf: one transform per leg, the state's stamps and positions exactly
    by_stamp = {header_ns(m): list(m.position) for m in list(legs)}
    matched = 0
    for msg in list(tf):
        stamps = {header_ns(t) for t in msg.transforms}
        assert len(stamps) == 1 and len(msg.transforms) == 3
        (stamp,) = stamps
        if stamp in by_stamp:
            matched += 1
            assert [t.transform.translation.x for t in msg.transforms] == by_stamp[stamp]
            assert [t.child_frame_id for t in msg.transforms] == [
                "robot3/leg_1", "robot3/leg_2", "robot3/leg_3"]
            assert {t.header.frame_id for t in msg.transforms} == {"odom"}
            assert all(t.transform.rotation.w == 1.0 for t in msg.transforms)
    assert matched > 20
    (ok,) = client.set_parameters("/robot3/crawler_sim", {"rest_length": [1.0, 0.75]})
    assert ok.successful, ok.reason
    assert wait_until(lambda: len(urdfs) == 2, 10.0)
    again = {j.name: j for j in URDF.from_xml_string(urdfs[1].data).joints}
    assert list(again["segment_2"].origin.xyz) == [0.75, 0.0, 0.0]


def test_without_the_standard_interfaces(client, launch, tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    hidden = tmp_path / "hidden"
    for package in ("simulation_interfaces", "control_msgs", "tf2_msgs"):
        (hidden / package).mkdir(parents=True)
        (hidden / package / "__init__.py").write_text(
            "raise ImportError('hidden by the test')\n")
    monkeypatch.setenv("PYTHONPATH", str(hidden))
    legs = client.subscribe(JointState, "state/legs")
    node = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=sim")
    assert wait_until(lambda: len(legs) > 5, 30.0), node.output
    lines = [line for line in node.output.splitlines() if "standard interfaces" in line]
    assert len(lines) == 1 and "crawler-ros build-interfaces" in lines[0], node.output
    assert client.call(SetBool, f"{SIM}/pause", SetBool.Request(data=True)).success
    assert client.call(Trigger, f"{SIM}/step", Trigger.Request()).success
    assert node.alive() and "Traceback" not in node.output


# -- recorded runs -----------------------------------------------------------------------------

def test_resim_of_a_run_with_resets_steps_and_goals(client, launch, tmp_path: Path) -> None:
    bag = tmp_path / "run"
    rec = launch("crawler_recorder", "--ros-args", "-p", f"output:={bag}")
    node, legs, segs, _clock = start(client, launch, "clock_mode:=sim", "rate:=50.0",
                                     "start_paused:=true", "command_timeout:=0.0",
                                     "eps_rate_limit:=0.7")
    for topic in ("state/legs", "state/segments", "state/events", "state/calls",
                  "state/pieces"):
        assert wait_until(lambda t=topic: f"recording /{t}" in rec.output, 30.0), rec.output
    rates = client.publisher(Float64MultiArray, "actuation/eps_rate")
    joints = client.publisher(JointState, "joint_commands")
    assert wait_until(lambda: rates.get_subscription_count() > 0
                      and joints.get_subscription_count() > 0, 10.0)
    rates.publish(Float64MultiArray(data=[0.0, -3.0]))
    for _ in range(20):
        assert step(client, 2).result == Result.RESULT_OK
        if wait_until(lambda: bool(segs) and list(segs[-1].velocity) == [0.0, -3.0], 1.0):
            break
    assert step(client, 8).result == Result.RESULT_OK
    handle = client.send_goal(FollowJointTrajectory, FJT, trajectory_goal(
        ["segment_1", "segment_2"], [(0.13, [0.3, -0.5]), (0.37, [-0.2, 0.1])]))
    assert step(client, 25).result == Result.RESULT_OK
    assert client.result(handle).status == GoalStatus.STATUS_SUCCEEDED
    assert reset(client, ResetSimulation.Request.SCOPE_STATE).result == Result.RESULT_OK
    joints.publish(JointState(name=["segment_1", "segment_2"], position=[0.333, -0.111]))
    for _ in range(20):
        assert step(client, 2).result == Result.RESULT_OK
        if wait_until(lambda: bool(segs) and list(segs[-1].velocity) != [0.0, 0.0], 1.0):
            break
    assert step(client, 30).result == Result.RESULT_OK
    assert reset(client, ResetSimulation.Request.SCOPE_TIME).result == Result.RESULT_OK
    fb: list = []
    done = client.result(client.send_goal(SimulateSteps, f"{SIM}/simulate_steps",
                                          SimulateSteps.Goal(steps=15), fb))
    assert done.status == GoalStatus.STATUS_SUCCEEDED
    assert set_state(client, SimulationState.STATE_PLAYING).result == Result.RESULT_OK
    n = len(legs)
    assert wait_until(lambda: len(legs) > n + 20, 20.0)
    assert set_state(client, SimulationState.STATE_PAUSED).result == Result.RESULT_OK
    n = len(segs)
    assert wait_until(lambda: len(segs) == n, 5.0)
    assert rec.stop(signal.SIGINT) == 0, rec.output
    node.stop()
    exe = str(Path(sys.executable).with_name("crawler-ros"))
    out = subprocess.run([exe, "resim", str(bag)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "largest deviation legs 0, tension 0 (ok" in out.stdout, out.stdout
    info = subprocess.run([exe, "info", str(bag)], capture_output=True, text=True, timeout=120)
    assert info.returncode == 0, info.stderr
    for text in ("calls:", "step_simulation steps=8 -> done 1", "follow_joint_trajectory",
                 "reset_simulation scope=2 -> done 1", "reset_simulation scope=1 -> done 1",
                 "simulate_steps steps=15 -> done 1", "set_simulation_state state=1"):
        assert text in info.stdout, info.stdout


def test_help_lists_the_standard_interfaces() -> None:
    out = subprocess.run([str(BIN / "crawler_sim"), "--help"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0
    for text in ("~/step_simulation", "~/follow_joint_trajectory", "joint_commands", "/tf",
                 "robot_description", "actions:"):
        assert text in out.stdout
    assert control_codes.OK == Result.RESULT_OK
