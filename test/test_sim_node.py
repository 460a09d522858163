"""``crawler_sim`` over real DDS: the node in a subprocess, this process as its user."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from ros_helpers import (  # noqa: E402
    BIN,
    diagnostic,
    fatal_line,
    header_ns,
    next_reports,
    reports,
    simulate_json,
    wait_until,
)
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from crawler_ros.model import Crawler, CrawlerParams, StasisDomain  # noqa: E402
from crawler_ros.model.strategies import gait_steps  # noqa: E402
from crawler_ros.timebase import stamp_ns, to_ns  # noqa: E402

PARAMS = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
ROOT = Path(__file__).resolve().parents[1]


def command(values: list[float]) -> Float64MultiArray:
    return Float64MultiArray(data=[float(v) for v in values])


def start_commanded(client, launch, states, *params: str, more_than: int = 2) -> tuple:
    """``crawler_sim --ros-args -p PARAM ...`` and a matched publisher on actuation/eps_rate:
    returns (node, publisher) once ``states`` (a subscribed box) has more than ``more_than``
    messages."""
    pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
    node = launch("crawler_sim", "--ros-args", *[x for p in params for x in ("-p", p)])
    assert wait_until(lambda: len(states) > more_than, 30.0)
    assert wait_until(lambda: pub.get_subscription_count() > 0, 10.0)
    return node, pub


def tick_rates(period: float, periods: int) -> list[tuple[float, ...]]:
    """The backward gait at tick resolution (phase = 5 ticks), then a few odd rates."""
    seq: list[tuple[float, ...]] = []
    for step in gait_steps("backward", 6.0, 5 * period) * periods:
        seq += [step.eps_rate] * 5
    return seq + [(0.3, -0.7), (-2.0, 1.0), (0.0, 0.0), (1.5, 1.5)]


def offline(seq: list[tuple[float, ...]], dt: float, tmp_path: Path) -> dict:
    """``crawler-ros simulate`` of the same rate sequence, as a user would run it."""
    return simulate_json([{"duration": dt, "eps_rate": list(r)} for r in seq],
                         tmp_path / "ticks.yaml")


class LockstepController:
    """Answers every /clock tick t_k with rate k of a sequence (the PX4-style handshake)."""

    def __init__(self, client, seq: list[tuple[float, ...]], period_ns: int,
                 prefix: str = "") -> None:
        self.seq, self.period_ns = seq, period_ns
        self.pub = client.publisher(Float64MultiArray, f"{prefix}actuation/eps_rate")
        self.clocks: list[int] = []
        client.subscribe(Clock, "/clock", callback=self.on_clock)

    def on_clock(self, msg: Clock) -> None:
        t = stamp_ns(msg.clock)
        self.clocks.append(t)
        k = t // self.period_ns
        if k < len(self.seq):
            # the first answer must not be lost before the command topic is matched
            wait_until(lambda: self.pub.get_subscription_count() > 0, 10.0)
            self.pub.publish(command(list(self.seq[k])))


@pytest.mark.parametrize("rtf", [0.0, 1.0, 4.0])
def test_lockstep_run_equals_offline_simulation(client, launch, tmp_path: Path,
                                                rtf: float) -> None:
    rate = 50.0
    period_ns = round(1e9 / rate)
    seq = tick_rates(1.0 / rate, 2)
    ctrl = LockstepController(client, seq, period_ns)
    legs = client.subscribe(JointState, "state/legs")
    segs = client.subscribe(JointState, "state/segments")
    node = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=lockstep",
                  "-p", f"rate:={rate}", "-p", f"real_time_factor:={rtf}",
                  "-p", "lockstep_timeout:=20.0", "-p", "command_timeout:=0.0")
    end = len(seq) * period_ns
    assert wait_until(lambda: any(header_ns(m) == end for m in list(legs))
                      and any(header_ns(m) == end for m in list(segs)), 60.0), node.output
    final = next(m for m in list(legs) if header_ns(m) == end)
    final_seg = next(m for m in list(segs) if header_ns(m) == end)
    want = offline(seq, period_ns * 1e-9, tmp_path)
    assert list(final.position) == pytest.approx(want["legs"], abs=1e-12)
    assert list(final_seg.position) == pytest.approx(want["eps"], abs=1e-12)
    assert list(final_seg.effort) == pytest.approx(want["tension"], abs=1e-12)
    # /clock: exact multiples of the period, one per tick, from 0
    clocks = sorted(set(ctrl.clocks))
    assert clocks[: len(seq) + 1] == [k * period_ns for k in range(len(seq) + 1)]
    assert "lockstep: no command" not in node.output


def test_segments_recording_determines_run(client, launch) -> None:
    """Offline re-simulation from state/segments (applied rates, tick stamps) gives state/legs."""
    legs = client.subscribe(JointState, "state/legs")
    segs = client.subscribe(JointState, "state/segments")
    pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
    launch("crawler_sim", "--ros-args", "-p", "rate:=200.0", "-p", "clock_mode:=wall")
    assert wait_until(lambda: len(legs) > 5, 30.0)
    for k in range(150):  # 1.5 s of changing commands, including gait-like reversals
        phase = (k // 25) % 3
        pub.publish(command([[0.0, -4.0], [4.0, 0.0], [-4.0, 4.0]][phase]))
        ticks = len(legs)  # each command held for two ticks (10 ms at 200 Hz)
        assert wait_until(lambda ticks=ticks: len(legs) >= ticks + 2, 10.0)
    n = len(segs)
    assert wait_until(lambda: len(legs) >= n + 5, 10.0)
    by_stamp = {header_ns(m): m for m in list(legs)}
    recorded = [m for m in list(segs) if header_ns(m) in by_stamp]
    stamps = [header_ns(m) for m in recorded]
    assert len(recorded) > 200 and stamps == sorted(stamps)
    first = recorded[0]
    crawler = Crawler(PARAMS, eps=list(first.position), legs=list(by_stamp[stamps[0]].position))
    worst = 0.0
    moved = False
    for prev, msg in zip(recorded, recorded[1:]):
        assert header_ns(msg) - header_ns(prev) > 0
        crawler.advance(tuple(msg.velocity), (header_ns(msg) - header_ns(prev)) * 1e-9)
        want = by_stamp[header_ns(msg)].position
        worst = max(worst, max(abs(a - b) for a, b in zip(crawler.legs, want)))
        moved = moved or any(msg.velocity)
    assert moved and worst <= 1e-12, worst
    assert crawler.tension == pytest.approx(list(recorded[-1].effort), abs=1e-12)


def test_watchdog_zeroes_rates_and_rearms(client, launch) -> None:
    segs = client.subscribe(JointState, "state/segments")
    node, pub = start_commanded(client, launch, segs, "rate:=100.0", "command_timeout:=0.3",
                                more_than=3)
    pub.publish(command([0.5, 0.0]))
    assert wait_until(lambda: list(segs[-1].velocity) == [0.5, 0.0], 5.0)
    moving_from = header_ns(segs[-1])
    assert wait_until(lambda: list(segs[-1].velocity) == [0.0, 0.0], 5.0)
    stopped_at = header_ns(next(m for m in list(segs) if header_ns(m) > moving_from
                            and list(m.velocity) == [0.0, 0.0]))
    assert 0.25e9 <= stopped_at - moving_from <= 0.6e9
    assert wait_until(lambda: "no valid command for 0.3 s" in node.output, 5.0)
    ticks = len(segs)  # half a second more of the simulator's ticks (100 Hz)
    assert wait_until(lambda: len(segs) >= ticks + 50, 10.0)
    assert node.output.count("no valid command for 0.3 s") == 1  # said once
    pub.publish(command([0.0, 0.5]))
    assert wait_until(lambda: list(segs[-1].velocity) == [0.0, 0.5], 5.0)
    assert wait_until(lambda: "watchdog re-armed" in node.output, 5.0)


def paused(client, diags: list, legs: list) -> tuple[int, int]:
    """Pause crawler_sim; once it reports so, and its last state (at the simulated time of
    that report) is in: (states received, stamp of the last)."""
    assert client.call(SetBool, "/crawler_sim/pause", SetBool.Request(data=True)).success
    assert wait_until(lambda: diagnostic(diags, "crawler_sim", "paused") == "true", 10.0)
    at = to_ns(float(reports(diags, "crawler_sim")[-1]["sim_time"]))
    assert wait_until(lambda: header_ns(legs[-1]) == at, 10.0), (header_ns(legs[-1]), at)
    return len(legs), at


def test_pause_step_reset(client, launch) -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    legs = client.subscribe(JointState, "state/legs")
    segs = client.subscribe(JointState, "state/segments")
    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    _node, pub = start_commanded(client, launch, legs, "clock_mode:=sim", "rate:=20.0",
                                 "command_timeout:=0.0")
    pub.publish(command([0.0, -2.0]))
    assert wait_until(lambda: bool(segs) and list(segs[-1].velocity) == [0.0, -2.0], 5.0)
    assert client.call(Trigger, "/crawler_sim/step", Trigger.Request()).success is False
    count, last = paused(client, diags, legs)
    assert len(next_reports(diags, "crawler_sim", 2)) == 2  # two seconds of the node's clock
    assert len(legs) == count  # paused: no ticks, sim time frozen
    res = client.call(Trigger, "/crawler_sim/step", Trigger.Request())
    assert res.success
    assert wait_until(lambda: len(legs) == count + 1, 5.0)
    assert len(next_reports(diags, "crawler_sim", 1)) == 1
    assert len(legs) == count + 1 and header_ns(legs[-1]) == last + 50_000_000
    assert client.call(Trigger, "/crawler_sim/reset", Trigger.Request()).success
    assert wait_until(lambda: list(legs[-1].position) == [0.0, 1.0, 2.0], 5.0)
    assert list(segs[-1].position) == [0.0, 0.0]
    assert client.call(SetBool, "/crawler_sim/pause", SetBool.Request(data=False)).success
    assert wait_until(lambda: len(legs) > count + 5, 5.0)


def test_lockstep_services_and_parameters(client, launch) -> None:
    """In lockstep the executor (the EventsExecutor) runs every tick: services and parameter
    changes must still be answered between ticks."""
    from diagnostic_msgs.msg import DiagnosticArray

    legs = client.subscribe(JointState, "state/legs")
    clock = client.subscribe(Clock, "/clock")
    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    client.publisher(Float64MultiArray, "actuation/eps_rate")  # a controller that is silent
    node = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=lockstep",
                  "-p", "rate:=100.0", "-p", "lockstep_timeout:=0.02",
                  "-p", "command_timeout:=0.0")
    assert wait_until(lambda: len(clock) > 5, 30.0), node.output  # ticks on the timeout
    count, last = paused(client, diags, legs)
    assert len(next_reports(diags, "crawler_sim", 1)) == 1  # a second of the node's clock
    assert len(legs) == count  # paused
    assert client.call(Trigger, "/crawler_sim/step", Trigger.Request()).success
    assert wait_until(lambda: len(legs) == count + 1, 5.0)
    assert header_ns(legs[-1]) == last + 10_000_000
    (bad,) = client.set_parameters("/crawler_sim", {"friction_forward": [0.0]})
    assert not bad.successful and "must be > 0" in bad.reason
    (ok,) = client.set_parameters("/crawler_sim", {"friction_backward": [1.8]})
    assert ok.successful, ok.reason
    assert client.call(Trigger, "/crawler_sim/reset", Trigger.Request()).success
    assert client.call(SetBool, "/crawler_sim/pause", SetBool.Request(data=False)).success
    assert wait_until(lambda: len(legs) > count + 5, 5.0)
    assert node.alive() and "Traceback" not in node.output


def test_two_namespaced_crawlers(client, launch) -> None:
    one = client.subscribe(JointState, "/robot1/state/legs")
    two = client.subscribe(JointState, "/robot2/state/legs")
    pub = client.publisher(Float64MultiArray, "/robot1/actuation/eps_rate")
    launch("crawler_sim", "--ros-args", "-r", "__ns:=/robot1", "-p", "command_timeout:=0.0",
           name="robot1")
    launch("crawler_sim", "--ros-args", "-r", "__ns:=/robot2", name="robot2")
    assert wait_until(lambda: len(one) > 2 and len(two) > 2, 30.0)
    assert wait_until(lambda: pub.get_subscription_count() > 0, 10.0)
    pub.publish(command([0.0, -3.0]))
    assert wait_until(lambda: one[-1].position[2] < 1.5, 10.0)
    assert list(two[-1].position) == [0.0, 1.0, 2.0]


BAD_COMMANDS = [
    ([1.0], "expected 2 values, got 1"),
    ([1.0, 2.0, 3.0], "expected 2 values, got 3"),
    ([], "expected 2 values, got 0"),
    ([math.nan, 0.0], "eps_rate[0]: must be finite"),
    ([0.0, math.inf], "eps_rate[1]: must be finite"),
    ([-math.inf, 0.0], "eps_rate[0]: must be finite"),
    ([11.0, 0.0], "exceeds max_eps_rate 10"),
    ([0.0, -10.5], "exceeds max_eps_rate 10"),
]


def test_bad_commands_are_rejected_and_node_survives(client, launch) -> None:
    segs = client.subscribe(JointState, "state/segments")
    rejected = client.subscribe(String, "/crawler_sim/rejected")
    node, pub = start_commanded(client, launch, segs, "max_eps_rate:=10.0",
                                "command_timeout:=0.0")
    pub.publish(command([0.5, 0.5]))
    assert wait_until(lambda: list(segs[-1].velocity) == [0.5, 0.5], 5.0)
    for k, (data, reason) in enumerate(BAD_COMMANDS):
        msg = Float64MultiArray()
        msg.data = data
        pub.publish(msg)
        assert wait_until(lambda k=k: len(rejected) == k + 1, 5.0), node.output
        assert reason in rejected[-1].data
    ticks = len(segs)  # the node survived the last one: it goes on ticking
    assert wait_until(lambda: len(segs) > ticks + 2, 10.0) and node.alive()
    domain = StasisDomain(PARAMS)
    assert all(list(m.velocity) in ([0.0, 0.0], [0.5, 0.5]) for m in list(segs))
    assert domain.contains(list(segs[-1].effort), 1e-9)
    assert node.output.count("rejected command:") == len(BAD_COMMANDS)
    pub.publish(command([-0.5, 0.0]))
    assert wait_until(lambda: list(segs[-1].velocity) == [-0.5, 0.0], 5.0)


def test_parameter_changes_validated_through_service(client, launch) -> None:
    segs = client.subscribe(JointState, "state/segments")
    node, pub = start_commanded(client, launch, segs, "command_timeout:=0.0")
    pub.publish(command([0.0, -2.0]))  # leg 3 ends up sliding back: T_2 = F- = 1.5
    assert wait_until(lambda: segs[-1].effort[1] == pytest.approx(1.5, abs=1e-9), 10.0)
    pub.publish(command([0.0, 0.0]))
    bad = [
        ({"friction_forward": [0.0]}, "'friction_forward[0]': must be > 0"),
        ({"friction_forward": [-1.0, 1.0, 1.0]}, "'friction_forward[0]': must be > 0"),
        ({"friction_backward": [1.0, 2.0]}, "one per leg"),
        ({"stiffness": [1.0]}, "one value per segment"),
        ({"stiffness": [1.0, math.nan]}, "'stiffness[1]': must be finite"),
        ({"stiffness": "stiff"}, "'stiffness': expected a list of numbers"),
        ({"rest_length": [1.0, 0.0]}, "'rest_length[1]': must be > 0"),
        ({"friction_backward": [1.2]}, "outside the stasis domain"),
        ({"initial_legs": [0.0, 5.0, 6.0]}, "outside the stasis domain"),
        ({"initial_eps": [0.0]}, "'initial_eps': expected 2 values"),
        ({"rate": -1.0}, ""),  # range of the descriptor
        ({"rate": "fast"}, ""),  # type of the descriptor
        ({"publish_every": 0}, ""),
        ({"clock_mode": "sim"}, ""),  # read-only
    ]
    for change, reason in bad:
        (result,) = client.set_parameters("/crawler_sim", change)
        assert not result.successful, change
        assert reason in result.reason, (change, result.reason)
    assert node.alive()
    n = len(segs)
    assert wait_until(lambda: len(segs) > n + 3, 5.0)  # still ticking
    assert StasisDomain(PARAMS).contains(list(segs[-1].effort), 1e-9)
    (ok,) = client.set_parameters("/crawler_sim", {"friction_backward": [1.6]})
    assert ok.successful, ok.reason
    (ok,) = client.set_parameters("/crawler_sim", {"friction_forward": [1, 1, 1]})  # ints ok
    assert ok.successful, ok.reason
    # every rejection logged once, whether rclpy's descriptor or our validation refused it
    assert node.output.count("rejected parameter change") == len(bad)


def test_degenerate_ratio_warns_and_regime_says_not_unique(client, launch) -> None:
    regime = client.subscribe(String, "state/regime")
    node, pub = start_commanded(client, launch, regime, "friction_backward:=[2.0]",
                                "command_timeout:=0.0", "rate:=100.0")
    assert "not unique" in node.output
    pub.publish(command([4.0, 0.0]))  # into the vertex (-2F+, -F+): every leg on a bound
    assert wait_until(lambda: "nonunique" in regime[-1].data, 10.0)
    assert regime[-1].data.split()[0] == "-++"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_clean_shutdown(client, launch, sig: int) -> None:
    legs = client.subscribe(JointState, "state/legs")
    node = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=sim", "-p",
                  "real_time_factor:=0.0", "-p", "rate:=1000.0")
    assert wait_until(lambda: len(legs) > 10, 30.0)
    assert node.stop(sig) == 0
    assert "Traceback" not in node.output and "FATAL" not in node.output


def test_params_file_is_loaded(client, launch, tmp_path: Path) -> None:
    from rcl_interfaces.srv import GetParameters

    text = (ROOT / "config" / "crawler.yaml").read_text()
    path = tmp_path / "crawler.yaml"
    path.write_text(text.replace("friction_backward: [1.5]", "friction_backward: [1.25]")
                    .replace("rate: 100.0", "rate: 40.0"))
    legs = client.subscribe(JointState, "/robot7/state/legs")
    launch("crawler_sim", "--ros-args", "--params-file", str(path), "-r", "__ns:=/robot7")
    assert wait_until(lambda: len(legs) > 2, 30.0)
    req = GetParameters.Request(names=["friction_backward", "rate", "clock_mode"])
    res = client.call(GetParameters, "/robot7/crawler_sim/get_parameters", req)
    assert list(res.values[0].double_array_value) == [1.25]
    assert res.values[1].double_value == 40.0 and res.values[2].string_value == "wall"


@pytest.mark.parametrize("command", [["crawler_sim", "--help"], ["crawler_sim", "-h"],
                                     ["python", "-m", "crawler_ros.nodes.sim_node", "--help"]])
def test_help_exits_0_without_starting(command: list[str]) -> None:
    exe = [sys.executable] if command[0] == "python" else [str(BIN / command[0])]
    out = subprocess.run([*exe, *command[1:]], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("usage: crawler_sim") and "eps_rate_limit (double" in out.stdout
    assert "actuation/joint_trajectory" in out.stdout and "waiting" not in out.stdout


@pytest.mark.parametrize("arg,message", [
    ("friction_forward:=[0.0]", "'friction_forward[0]': must be > 0"),
    ("clock_mode:=fast", "'clock_mode': must be one of wall, sim, lockstep"),
    ("initial_legs:=[0.0,4.0,5.0]", "outside the stasis domain"),
    ("rate:=abc", "parameter 'rate': expected a double (an integer is fine), got 'abc'"),
    ("publish_every:=2.5", "parameter 'publish_every': expected an integer, got 2.5"),
    ("start_paused:=3", "parameter 'start_paused': expected a bool"),
    ("use_sim_time:=true", "parameter 'use_sim_time': clock_mode wall runs on wall time"),
])
def test_invalid_startup_parameters_exit_2_with_one_line(launch, arg: str, message: str) -> None:
    """Wrong values and wrong types alike: exit 2 and one [FATAL] line naming the parameter."""
    node = launch("crawler_sim", "--ros-args", "-p", arg)
    assert node.proc.wait(30) == 2
    assert message in fatal_line(node.output), node.output


def test_integers_accepted_for_doubles(client, launch) -> None:
    segs = client.subscribe(JointState, "state/segments")
    node = launch("crawler_sim", "--ros-args", "-p", "rate:=100", "-p", "max_eps_rate:=10")
    assert wait_until(lambda: len(segs) > 2, 30.0), node.output
    assert node.stop() == 0


def test_name_clash_refused(client, launch) -> None:
    segs = client.subscribe(JointState, "state/segments")
    first = launch("crawler_sim", "--ros-args", name="first")
    assert wait_until(lambda: len(segs) > 2, 30.0), first.output
    second = launch("crawler_sim", "--ros-args", name="second")
    assert second.proc.wait(45) == 2, second.output
    assert "another node named /crawler_sim" in fatal_line(second.output), second.output
    n = len(segs)
    assert wait_until(lambda: len(segs) > n + 50, 10.0)  # the first one goes on, untroubled
    assert first.alive() and "FATAL" not in first.output, first.output


def test_stasis_polygon_follows_the_crawler() -> None:
    """The polygon marker is centred under the crawler's centroid, wherever it walked."""
    from crawler_ros.model import Regime, Slip
    from crawler_ros.nodes.state_messages import MarkerBuilder, stamp_of
    from crawler_ros.sim import TickResult

    builder = MarkerBuilder(PARAMS, "world")
    legs = [-40.0, -39.0, -38.0]
    tick = TickResult(0, legs, [0.0, 0.0], (0.0, 0.0), [0.5, -0.25], [0.0] * 3,
                      Regime((Slip.STILL,) * 3, (), True))
    markers = builder.build(tick, stamp_of(0)).markers
    poly, dot = markers[3], markers[4]
    assert poly.pose.position.x == -39.0 and markers[2].pose.position.x == -39.0
    scale = 1.0 / PARAMS.force_scale
    assert dot.pose.position.x == pytest.approx(-39.0 + 0.5 * scale)
    # around that centre, the stasis domain: leg 1 holds while -F+ <= -T_1 <= F-, so
    # T_1 spans [-F-, F+] = [-1.5, 1]
    xs = [p.x for p in poly.points]
    assert min(xs) == pytest.approx(-1.5 * scale) and max(xs) == pytest.approx(1.0 * scale)
