"""``crawler_gait`` driving ``crawler_sim`` in lock-step, separate processes, real DDS."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from ros_helpers import BIN, fatal_line, header_ns, next_reports, wait_until  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from std_srvs.srv import SetBool  # noqa: E402

RATE = 100.0
TICK_NS = 10_000_000
TAU = 0.1  # 10 ticks per phase
ROOT = Path(__file__).resolve().parents[1]


def array(values: list[float]) -> str:
    return "[" + ",".join(f"{float(v)!r}" for v in values) + "]"


def run_gait(client, launch, gait: str, amplitude: float, periods: int, k: list[float],
             length: list[float], fp: float, fm: float, *extra: str,
             period_s: float | None = None) -> list[JointState]:
    """Play ``periods`` periods in lock-step; return every state/legs message."""
    legs = client.subscribe(JointState, "state/legs")
    model = ["-p", f"stiffness:={array(k)}", "-p", f"rest_length:={array(length)}",
             "-p", f"friction_forward:=[{fp!r}]", "-p", f"friction_backward:=[{fm!r}]"]
    # nothing moves until every subscription of this test is matched: the run is fast
    sim = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=lockstep",
                 "-p", f"rate:={RATE}", "-p", "real_time_factor:=0.0",
                 "-p", "command_timeout:=0.0", "-p", "lockstep_timeout:=10.0",
                 "-p", "start_paused:=true", *model)
    gait_node = launch("crawler_gait", "--ros-args", "-p", "use_sim_time:=true",
                       "-p", f"gait:={gait}", "-p", f"amplitude:={amplitude!r}",
                       "-p", f"phase_duration:={TAU!r}", "-p", f"periods:={periods}",
                       *model, *extra)
    assert wait_until(lambda: all(client.matched(t) for t in client.subscriptions), 30.0), (
        sim.output + gait_node.output)
    assert client.call(SetBool, "/crawler_sim/pause", SetBool.Request(data=False)).success
    if period_s is None:
        period_s = (2 if gait == "sawtooth" else len(k) + 1 if gait == "lean" else 3) * TAU
    end = round(periods * period_s * 1e9) + TICK_NS
    assert wait_until(lambda: bool(legs) and header_ns(legs[-1]) >= end, 90.0), sim.output
    # the handshake started at once (no first answer lost) and never timed out
    assert "no command within" not in sim.output
    return list(legs)


def per_period(legs: list[JointState], period_ns: int, last: int) -> list[float]:
    """Leg displacement over one period, between period boundaries ``last-1`` and ``last``."""
    by = {header_ns(m): list(m.position) for m in legs}
    t1 = min(t for t in by if t >= last * period_ns)
    a, b = by[t1 - period_ns], by[t1]
    return [y - x for x, y in zip(a, b)]


CASES = [  # gait, amplitude, F-, expected displacement per period (MODEL.md), N = 2, k = L = 1
    ("backward", 6.0, 1.5, -(6.0 - (4 * 1.5 - 2 * 1.0))),
    ("backward", 9.0, 1.5, -(9.0 - (4 * 1.5 - 2 * 1.0))),
    ("forward", 3.0, 1.5, 3.0 - (5 * 1.0 - 1.5) / 2),
    ("forward", 7.0, 1.5, 7.0 - (5 * 1.0 - 1.5) / 2),
    ("both_ways", 5.0, 1.5, 2 * 1.5 - 1.0),
    ("both_ways", 8.0, 1.5, 2 * 1.5 - 1.0),
    ("sawtooth", 4.0, 1.5, 0.0),  # F+ < F- < 2F+: no net motion
    ("sawtooth", 4.0, 2.5, 4.0 - 3 * 1.0),  # F- > 2F+: L1 (d - 3F+/k1)
]


@pytest.mark.parametrize("gait,amplitude,fm,want", CASES,
                         ids=[f"{c[0]}-{c[1]}-{c[2]}" for c in CASES])
def test_open_loop_gaits_match_closed_forms(client, launch, gait: str, amplitude: float,
                                            fm: float, want: float) -> None:
    periods = 5
    legs = run_gait(client, launch, gait, amplitude, periods, [1.0, 1.0], [1.0, 1.0], 1.0, fm)
    phases = 2 if gait == "sawtooth" else 3
    d = per_period(legs, round(phases * TAU * 1e9), periods - 1)
    assert d == pytest.approx([want] * 3, abs=1e-9)


def test_lean_three_segments_moves_backward(client, launch) -> None:
    legs = run_gait(client, launch, "lean", 10.0, 5, [1.0] * 3, [1.0] * 3, 1.0, 2.5)
    d = per_period(legs, round(4 * TAU * 1e9), 4)
    assert max(d) < -0.5 and max(d) - min(d) < 1e-9  # backward, rigidly, every period


def test_closed_loop_goes_further_per_stroke_without_slipping_forward(client, launch) -> None:
    amplitude = 6.0
    legs = run_gait(client, launch, "backward", amplitude, 4, [1.0, 1.0], [1.0, 1.0], 1.0, 1.5,
                    "-p", "closed_loop:=true")
    x = [list(m.position) for m in legs]
    steps = [[b - a for a, b in zip(p, q)] for p, q in zip(x, x[1:])]
    assert max(max(s) for s in steps) <= 1e-12  # no leg ever moves forward
    total = x[-1][0] - x[0][0]
    open_loop = -(amplitude - (4 * 1.5 - 2 * 1.0))  # same stroke 4A per period
    assert total < 3.5 * open_loop  # > 3 periods' worth of the open loop in 4 periods


def test_gait_file_and_phase_topic(client, launch) -> None:
    phase = client.subscribe(String, "gait/phase")
    legs = run_gait(client, launch, "file", 6.0, 5, [1.0, 1.0], [1.0, 1.0], 1.0, 1.5,
                    "-p", f"gait_file:={ROOT / 'config' / 'gait_example.yaml'}", period_s=1.5)
    d = per_period(legs, round(1.5e9), 4)
    assert d == pytest.approx([-(6.0 - 4.0)] * 3, abs=1e-9)  # the backward gait, from a file
    assert wait_until(lambda: any("gait=file period=4" in m.data for m in list(phase)), 10.0)


def test_three_segment_gait_file_and_closed_loop_start_without_segments(
        client, launch, tmp_path: Path) -> None:
    """N from the gait file (and the closed loop from its own parameters) with segments left
    at 0: before, both were checked with N = 2 and refused at start-up."""
    from crawler_ros.model import Crawler, CrawlerParams
    from crawler_ros.model.strategies import gait_steps

    phases = gait_steps("lean", 10.0, TAU, 3)
    path = tmp_path / "lean3.yaml"
    path.write_text("".join(f"- {{duration: {s.duration!r}, eps_rate: {list(s.eps_rate)}}}\n"
                            for s in phases))
    legs = run_gait(client, launch, "file", 10.0, 3, [1.0] * 3, [1.0] * 3, 1.0, 2.5,
                    "-p", f"gait_file:={path}", period_s=4 * TAU)
    crawler = Crawler(CrawlerParams([1.0] * 3, [1.0] * 3, 1.0, 2.5))
    for _ in range(3):
        for step in phases:
            crawler.advance(step.eps_rate, step.duration)
    by = {header_ns(m): list(m.position) for m in legs}
    assert by[round(3 * 4 * TAU * 1e9)] == pytest.approx(crawler.legs, abs=1e-9)


def test_closed_loop_of_three_segments_starts_without_segments(client, launch) -> None:
    legs = run_gait(client, launch, "lean", 10.0, 2, [1.0] * 3, [1.0] * 3, 1.0, 2.5,
                    "-p", "closed_loop:=true")
    assert legs[-1].position[0] < legs[0].position[0] - 0.5  # it went backward


def test_a_two_segment_gait_on_a_three_segment_crawler_ends_in_one_line(client,
                                                                        launch) -> None:
    launch("crawler_sim", "--ros-args", "-p", "stiffness:=[1.0,1.0,1.0]",
           "-p", "rest_length:=[1.0,1.0,1.0]")
    gait = launch("crawler_gait", "--ros-args", "-p", "gait:=backward")
    assert gait.proc.wait(60) == 2
    assert "[FATAL]" in fatal_line(gait.output) and "3 segments" in fatal_line(gait.output)


def test_invalid_gait_parameters_are_rejected(client, launch) -> None:
    node = launch("crawler_gait", "--ros-args", "-p", "gait:=moonwalk")
    assert node.proc.wait(30) == 2
    assert "'gait': must be one of backward" in node.output
    node = launch("crawler_gait", "--ros-args", "-p", "segments:=2", name="gait2")
    assert wait_until(lambda: "crawler_gait:" in node.output, 30.0)
    bad = [({"amplitude": -1.0}, "'amplitude': must be > 0"),
           ({"periods": -3}, "'periods': must be >= 0"),
           ({"gait": "sawtooth", "closed_loop": True}, "closed_loop"),
           ({"gait_file": "/nonexistent.yaml", "gait": "file"}, "cannot read")]
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    for change, reason in bad:  # several names: set one after the other, the last one fails
        req = SetParameters.Request(parameters=[Parameter(n, value=v).to_parameter_msg()
                                                for n, v in change.items()])
        res = client.call(SetParameters, "/crawler_gait/set_parameters", req)
        assert any(not r.successful for r in res.results), change
        assert any(reason in r.reason for r in res.results), (change, res.results)
    assert node.alive()


def test_a_finite_gait_ends_the_run(client, launch) -> None:
    """Lock-step: the gait answers its last clock with zero rates and exits 0 with a summary;
    the simulator then holds time and says so once."""
    from diagnostic_msgs.msg import DiagnosticArray

    legs = client.subscribe(JointState, "state/legs")
    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    sim = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=lockstep",
                 "-p", f"rate:={RATE}", "-p", "real_time_factor:=0.0",
                 "-p", "command_timeout:=0.0", "-p", "lockstep_timeout:=10.0")
    # the run is over in well under a second: our subscription must be matched before it
    assert wait_until(lambda: client.matched("state/legs"), 30.0), sim.output
    gait = launch("crawler_gait", "--ros-args", "-p", "use_sim_time:=true",
                  "-p", f"phase_duration:={TAU!r}", "-p", "periods:=2")
    assert gait.proc.wait(60) == 0, gait.output + sim.output
    summary = [line for line in gait.output.splitlines() if line.startswith("[crawler_gait]")]
    assert len(summary) == 1 and "2 period(s) played in 0.6 s" in summary[0], gait.output
    end = round(2 * 3 * TAU * 1e9)
    assert wait_until(lambda: "waiting for a controller" in sim.output, 10.0), sim.output
    count = len(legs)
    # three more seconds of the simulator's own clock (its reports): still no tick, said once
    assert len(next_reports(diags, "crawler_sim", 3)) == 3
    assert len(legs) == count
    holds = [line for line in sim.output.splitlines() if "waiting for a controller" in line]
    # said once before the gait came (t=0), once after it left
    assert len(holds) == 2 and not holds[1].rstrip().endswith("t=0"), sim.output
    assert sim.alive()
    # the gait knows N from the latched state/model: it answers the very first clock
    assert "of clock t=0;" not in sim.output, sim.output
    # the last answer (zero rates) covers [end, end + tick]; on a busy machine the gait's
    # departure can reach the simulator after a lockstep_timeout, which then goes on with
    # that last command: time may pass, the crawler does not move
    last = [m for m in legs if header_ns(m) >= end]
    assert last and all(list(m.position) == list(last[0].position) for m in last)
    extra = len(last) - 2  # the states at end and end + tick
    assert extra <= sim.output.count("no command within"), sim.output


def test_help_and_parameter_types(launch) -> None:
    import sys

    for command in ([str(BIN / "crawler_gait"), "--help"], [str(BIN / "crawler_gait"), "-h"],
                    [sys.executable, "-m", "crawler_ros.nodes.gait_node", "--help"]):
        out = subprocess.run(command, capture_output=True, text=True, timeout=60)
        assert out.returncode == 0 and "usage: crawler_gait" in out.stdout
        assert "periods (integer, default 0" in out.stdout
    for arg, text in [("amplitude:=x", "parameter 'amplitude': expected a double"),
                      ("periods:=2.5", "parameter 'periods': expected an integer, got 2.5"),
                      ("command_rate:=abc", "parameter 'command_rate': expected a double")]:
        node = launch("crawler_gait", "--ros-args", "-p", arg, name=arg.split(":")[0])
        assert node.proc.wait(30) == 2, node.output
        assert text in fatal_line(node.output), node.output
    node = launch("crawler_gait", "--ros-args", "-p", "amplitude:=6", "-p", "segments:=2",
                  name="ints")
    assert wait_until(lambda: "crawler_gait: backward" in node.output, 30.0), node.output
    assert node.stop() == 0
