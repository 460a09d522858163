"""A run driven by targets or trajectories, recorded with the recorder's default topics, holds
its commands and re-simulates exactly (real sim, recorder and client processes on DDS).

Targets reached and trajectory knots inside a tick make the tick's state carry a mean rate
only; ``state/pieces`` carries the pieces the simulator followed. The control: the same
recording without them does not re-simulate (the test can fail)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from readers import read_with_rosbags  # noqa: E402
from ros_helpers import next_reports, received, wait_until  # noqa: E402

from crawler_ros.analysis import load_run, resimulate  # noqa: E402
from crawler_ros.cli.bagtools import RESIM_TOLERANCE  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: trajectory knots (seconds after now, eps), none on a 10 ms tick
KNOTS = [(0.333_333_333, [2.0, 0.0]), (0.777_777_777, [2.0, -3.0]),
         (1.123_456_789, [-1.5, 1.0]), (1.501_234_567, [0.5, -0.25])]
TARGETS = [3.3333, -5.5555]  # at eps_rate_limit 10: segment 1 stops inside a tick


def _trajectory() -> object:
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory(joint_names=["segment_1", "segment_2"])
    for t, pos in KNOTS:
        ns = round(t * 1e9)
        msg.points.append(JointTrajectoryPoint(
            positions=pos, time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9)))
    return msg


@pytest.mark.parametrize("command", ["target", "trajectory"])
def test_a_commanded_run_is_recorded_with_its_commands_and_resims(
        client, launch, tmp_path: Path, command: str) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectory

    bag = tmp_path / "run"
    rec = launch("crawler_recorder", "--ros-args", "-p", f"output:={bag}")  # default topics
    sim = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=sim", "-p", "rate:=100.0",
                 "-p", "real_time_factor:=2.0", "-p", "eps_rate_limit:=10.0",
                 "-p", "max_eps_rate:=100.0")
    segments = client.subscribe(JointState, "state/segments")
    if command == "target":
        topic, pub = "actuation/eps", client.publisher(Float64MultiArray, "actuation/eps")
        msg: object = Float64MultiArray(data=TARGETS)
        final = TARGETS
    else:
        topic = "actuation/joint_trajectory"
        pub = client.publisher(JointTrajectory, topic)
        msg, final = _trajectory(), KNOTS[-1][1]
    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    # the simulator and the recorder both listen before the command goes out, and the
    # recorder takes the states (its readers of state/* were made in one discovery pass)
    assert wait_until(lambda: pub.get_subscription_count() >= 2, 30.0)
    assert wait_until(lambda: received(diags, "/state/legs") > 0
                      and received(diags, "/state/pieces") >= 0
                      and received(diags, f"/{topic}") >= 0, 30.0), rec.output
    pub.publish(msg)

    def arrived() -> bool:
        last = client.last("state/segments")
        return last is not None and all(abs(a - b) < 1e-12 for a, b in
                                        zip(last.position, final))
    assert wait_until(arrived, 60.0), client.last("state/segments")
    seen = len(segments)
    assert wait_until(lambda: len(segments) > seen + 20, 30.0)  # some ticks at rest
    # the recorder has what the simulator reports it published (a recorder behind on a
    # loaded machine lost the ticks at rest when the simulator was stopped at once)
    sent = int(next_reports(diags, "crawler_sim", 1)[-1]["published segments"])
    assert wait_until(lambda: received(diags, "/state/segments") >= sent, 30.0), rec.output
    assert sim.stop() == 0
    assert rec.stop() == 0, rec.output

    counts = read_with_rosbags(bag)  # an independent reader
    assert counts.get(f"/{topic}") == 1, counts
    assert counts.get("/state/pieces", 0) >= 1, counts  # a rate changed inside a tick
    out = subprocess.run([sys.executable, "-m", "crawler_ros.cli.main", "resim", str(bag)],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 0 and "(ok" in out.stdout, out.stdout + out.stderr
    run = load_run(bag)
    assert run.segments[0][1] == [0.0, 0.0]  # recorded from before the motion
    r = resimulate(run)
    assert r.compared > 100 and r.events > 0
    assert max(r.max_leg_deviation, r.max_tension_deviation) <= RESIM_TOLERANCE
    if command == "trajectory":  # the control: the mean rates alone miss the knots
        blind = resimulate(dataclasses.replace(run, pieces={}))
        assert blind.max_leg_deviation > 1e3 * RESIM_TOLERANCE, blind
