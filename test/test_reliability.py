"""Reliability: soak with the recorder, command flood, fuzzing, clean shutdown of every node."""

from __future__ import annotations

import math
import os
import re
import signal
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from cli_helpers import cli  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from readers import metadata_counts, read_with_rosbags  # noqa: E402
from ros_helpers import (  # noqa: E402
    diagnostic,
    header_ns,
    next_reports,
    received,
    wait_until,
)
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from std_srvs.srv import SetBool  # noqa: E402

from crawler_ros.model import CrawlerParams, StasisDomain  # noqa: E402

#: 20 s in the suite; CRAWLER_SOAK_S=600 for a long soak (same assertions)
SOAK_S = float(os.environ.get("CRAWLER_SOAK_S", "20"))
PROGRAMS = Path(__file__).parent / "programs"
DOMAIN = StasisDomain(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5))


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS")


def published(output: str) -> dict[str, int]:
    """Per state topic, what crawler_sim says it published (its last line)."""
    m = re.search(r"\[crawler_sim\] \d+ ticks, published (.*), commands", output)
    assert m, output[-2000:]
    return {f"/state/{k}": int(v) for k, v in
            (item.split("=") for item in m.group(1).split(", "))}


def recorder_listens(client, diags: list, topics: tuple[str, ...]) -> bool:
    """The recorder's readers of ``topics`` are in the graph and it has received the latched
    state/model: the simulator and the recorder have matched each other's endpoints."""
    return (all(any(i.node_name == "crawler_recorder"
                    for i in client.node.get_subscriptions_info_by_topic(t)) for t in topics)
            and received(diags, "/state/model") >= 1)


@pytest.mark.slow
def test_soak_at_1khz_with_recorder(client, launch, tmp_path: Path) -> None:
    """Zero lost messages, flat memory, exact re-simulation."""
    from diagnostic_msgs.msg import DiagnosticArray

    bag = tmp_path / "soak"
    legs = client.subscribe(JointState, "state/legs")
    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    states = ("/state/legs", "/state/segments", "/state/regime")
    rec = launch("crawler_recorder", "--ros-args", "-p", f"output:={bag}", "-p",
                 "topics:=['state/legs', 'state/segments', 'state/regime', 'state/model']")
    sim = launch("crawler_sim", "--ros-args", "-p", "rate:=1000.0",
                 "-p", "command_timeout:=0.0", "-p", "start_paused:=true")
    assert wait_until(lambda: "recording /state/segments" in rec.output
                      and "recording /state/legs" in rec.output
                      and "recording /state/regime" in rec.output, 30.0), rec.output
    # the recorder's subscriptions match the simulator's publishers; then one more report
    # of the simulator, a second of its own time to take the last of them in
    assert wait_until(lambda: recorder_listens(client, diags, states), 30.0), rec.output
    assert len(next_reports(diags, "crawler_sim", 1)) == 1
    assert client.call(SetBool, "/crawler_sim/pause", SetBool.Request(data=False)).success
    pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
    assert wait_until(lambda: pub.get_subscription_count() > 0, 20.0)
    rss: dict[str, list[tuple[float, float]]] = {"sim": [], "recorder": []}
    start = time.monotonic()
    k = 0
    while (now := time.monotonic() - start) < SOAK_S:  # bounded in time
        pub.publish(Float64MultiArray(data=[[0.0, -3.0], [3.0, 0.0], [-3.0, 3.0]][k // 25 % 3]))
        k += 1
        if k % 50 == 0:
            rss["sim"].append((now, rss_mb(sim.proc.pid)))
            rss["recorder"].append((now, rss_mb(rec.proc.pid)))
        time.sleep(0.02)
    # paused, then stopped once the recorder has what the simulator reports it sent: DDS
    # repairs a reliable stream only while its writer lives (a node that ends at once takes
    # the repair of its last samples with it)
    assert client.call(SetBool, "/crawler_sim/pause", SetBool.Request(data=True)).success

    def caught_up() -> bool:
        ours = {t: diagnostic(diags, "crawler_sim", f"published {t.rsplit('/', 1)[1]}")
                for t in states}
        return all(v is not None and received(diags, t) == int(v) for t, v in ours.items())

    wait_until(caught_up, 30.0)  # else the counts below say what was lost
    assert sim.stop() == 0
    sent_per_topic = published(sim.output)
    sent = sent_per_topic["/state/legs"]
    wait_until(lambda: all(received(diags, t) == sent_per_topic[t] for t in states), 10.0)
    assert rec.stop() == 0
    recorded = metadata_counts(bag)
    for topic in ("/state/legs", "/state/segments", "/state/regime"):
        assert recorded[topic] == sent_per_topic[topic], (topic, sent_per_topic, recorded)
    assert read_with_rosbags(bag)["/state/legs"] == sent
    for name, samples in rss.items():  # after the first 5 s (imports, caches warm)
        steady = [mb for t, mb in samples if t >= 5.0]
        assert max(steady) - steady[0] < 10.0, (name, steady[0], max(steady))
    res = cli("resim", str(bag))
    assert res.returncode == 0 and "largest deviation legs 0," in res.stdout, res.stdout
    print(f"soak: {sent} states sent, {recorded['/state/legs']} recorded; RSS sim "
          f"{rss['sim'][0][1]:.1f}->{rss['sim'][-1][1]:.1f} MB, recorder "
          f"{rss['recorder'][0][1]:.1f}->{rss['recorder'][-1][1]:.1f} MB; {len(legs)} seen")


def test_command_flood_latest_wins(client, launch) -> None:
    """A flood of commands from another process (a third invalid), then a fresh command: it
    takes effect within a few ticks; the node stays up and the state stays valid."""
    import subprocess
    import sys

    from ros_helpers import ros_env

    segs = client.subscribe(JointState, "state/segments", depth=5000)
    sim = launch("crawler_sim", "--ros-args", "-p", "rate:=1000.0", "-p",
                 "command_timeout:=0.0", "-p", "max_eps_rate:=10.0")
    pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
    assert wait_until(lambda: pub.get_subscription_count() > 0 and len(segs) > 5, 30.0)
    log_dir = Path(sim.log_path).parent
    flood = subprocess.run([sys.executable, str(PROGRAMS / "flood.py"), "20000", "5.0"],
                           env=ros_env(int(os.environ["ROS_DOMAIN_ID"]), log_dir),
                           capture_output=True, text=True, timeout=60)
    assert flood.returncode == 0 and flood.stdout.startswith("sent "), flood.stderr
    assert int(flood.stdout.split()[1]) > 1000
    fresh = [0.123, -0.456]  # tagged: the flood never sends it
    sent_ns = time.time_ns()
    pub.publish(Float64MultiArray(data=fresh))
    assert wait_until(lambda: list(segs[-1].velocity) == fresh, 10.0), sim.output[-2000:]
    first = next(m for m in list(segs) if list(m.velocity) == fresh)
    delay = (header_ns(first) - sent_ns) / 1e9
    print(f"fresh command applied {delay * 1e3:.1f} ms after it was sent")
    assert delay < 2.0, delay  # not a backlog of stale commands (23 s before the fix)
    assert sim.alive() and DOMAIN.contains(list(segs[-1].effort), 1e-9), sim.output[-2000:]
    assert wait_until(lambda: "rejected command:" in sim.output, 10.0), sim.output[-2000:]


def test_huge_command_refused_before_it_is_read(client, launch) -> None:
    """A 64 MB command is refused by its size, with the reason; memory does not follow."""
    import array

    rejected = client.subscribe(String, "/crawler_sim/rejected")
    segs = client.subscribe(JointState, "state/segments")
    sim = launch("crawler_sim", "--ros-args", "-p", "command_timeout:=0.0")
    pub = client.publisher(Float64MultiArray, "actuation/eps_rate", depth=1)
    assert wait_until(lambda: pub.get_subscription_count() > 0 and len(segs) > 2, 30.0)
    before = rss_mb(sim.proc.pid)
    pub.publish(Float64MultiArray(data=array.array("d", bytes(8 * 8_000_000))))
    assert wait_until(lambda: len(rejected) == 1, 30.0), sim.output
    assert "larger than the limit" in rejected[0].data
    assert rss_mb(sim.proc.pid) - before < 200.0  # the bytes, not 8M Python floats (~700 MB)
    # the simulator makes its command reader again to give the memory back (wall mode):
    # what is sent before the new reader has matched is lost, as for a late subscriber, so
    # the fresh command is sent until it is applied (latest wins: the same command again)
    assert wait_until(lambda: "re-subscribed to give back the memory" in sim.output, 10.0), \
        sim.output

    def applied() -> bool:
        pub.publish(Float64MultiArray(data=[0.5, 0.5]))
        return wait_until(lambda: list(segs[-1].velocity) == [0.5, 0.5], 0.5)

    assert wait_until(applied, 10.0), sim.output[-2000:]
    assert sim.alive()


def test_rate_changes_and_use_sim_time_never_freeze_the_node(client, launch) -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    segs = client.subscribe(JointState, "state/segments")
    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    sim = launch("crawler_sim", "--ros-args", "-p", "command_timeout:=0.0")
    assert wait_until(lambda: len(segs) > 2, 30.0)
    (ok,) = client.set_parameters("/crawler_sim", {"rate": 1e-3})
    assert ok.successful, ok.reason
    # the worker waits for the next tick, 1000 s away: seconds of the node's clock (its
    # reports), the last two without a tick between them
    quiet = next_reports(diags, "crawler_sim", 3)
    assert len(quiet) == 3 and quiet[1]["ticks"] == quiet[2]["ticks"], quiet
    (ok,) = client.set_parameters("/crawler_sim", {"rate": 100.0})
    n = len(segs)
    t0 = time.monotonic()
    assert wait_until(lambda: len(segs) > n + 5, 10.0)
    assert time.monotonic() - t0 < 5.0  # at once, not after the 1000 s of the old period
    (bad,) = client.set_parameters("/crawler_sim", {"use_sim_time": True})
    assert not bad.successful and "clock_mode wall runs on wall time" in bad.reason
    n = len(segs)
    assert wait_until(lambda: len(segs) > n + 5, 10.0) and sim.alive()


def test_slow_lockstep_answers_services_and_signals_at_once(client, launch) -> None:
    """0.025 Hz at real time: a tick every 40 s; services and SIGTERM still within a second."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
    client.subscribe(Clock, "/clock", callback=lambda _m: pub.publish(
        Float64MultiArray(data=[0.0, 0.0])))
    legs = client.subscribe(JointState, "state/legs")
    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    sim = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=lockstep", "-p",
                 "rate:=0.025", "-p", "real_time_factor:=1.0", "-p", "command_timeout:=0.0")
    assert wait_until(lambda: len(legs) >= 1, 30.0), sim.output  # t = 0 is out
    # the answer is in (the simulator reports it accepted); the next tick is 40 s away
    assert wait_until(lambda: int(diagnostic(diags, "crawler_sim", "commands_accepted")
                                  or 0) >= 1, 30.0), sim.output
    for paused in (True, False):
        t0 = time.monotonic()
        assert client.call(SetBool, "/crawler_sim/pause", SetBool.Request(data=paused)).success
        assert time.monotonic() - t0 < 1.0
    t0 = time.monotonic()
    assert sim.stop(signal.SIGTERM) == 0
    assert time.monotonic() - t0 < 1.5, sim.output
    assert "Traceback" not in sim.output


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_slow_wall_clock_ends_at_once(client, launch, sig: int) -> None:
    """rate 1e-3 Hz in wall mode: the next tick is 1000 s away; a signal ends it at once."""
    from diagnostic_msgs.msg import DiagnosticArray

    diags = client.subscribe(DiagnosticArray, "/diagnostics")
    sim = launch("crawler_sim", "--ros-args", "-p", "rate:=0.001")
    assert wait_until(lambda: "crawler_sim: N=2" in sim.output, 30.0), sim.output
    # the worker has started (it reports running: t = 0 is out) and waits for the next
    # tick, 1000 s away
    assert wait_until(lambda: diagnostic(diags, "crawler_sim", "state") == "running", 30.0), \
        sim.output
    t0 = time.monotonic()
    assert sim.stop(sig) == 0
    assert time.monotonic() - t0 < 1.5, sim.output
    assert "Traceback" not in sim.output


@pytest.fixture
def fuzz_target(client, launch):
    sim = launch("crawler_sim", "--ros-args", "-p", "command_timeout:=0.0",
                 "-p", "max_eps_rate:=10.0")
    rejected = client.subscribe(String, "/crawler_sim/rejected")
    segs = client.subscribe(JointState, "state/segments")
    pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
    assert wait_until(lambda: pub.get_subscription_count() > 0 and len(segs) > 2, 30.0)
    return sim, pub, rejected, segs


FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(-20.0, 20.0))
PARAM_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5), st.booleans(),
    st.text(max_size=5), st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    st.lists(st.floats(-3.0, 3.0), max_size=4), st.lists(st.integers(-3, 3), max_size=4))
PARAM_NAMES = st.sampled_from(["stiffness", "rest_length", "friction_forward",
                               "friction_backward", "initial_eps", "initial_legs", "rate",
                               "command_timeout", "max_eps_rate", "real_time_factor",
                               "lockstep_timeout", "frame_id", "publish_every", "marker_rate",
                               "clock_mode"])
FUZZ = settings(max_examples=40, deadline=None, derandomize=True,
                suppress_health_check=list(HealthCheck))


def test_fuzz_commands(client, fuzz_target) -> None:
    sim, pub, rejected, segs = fuzz_target

    @FUZZ
    @given(st.lists(FLOATS, max_size=4))
    def one(data: list[float]) -> None:
        before = len(rejected)
        invalid = len(data) != 2 or any(not math.isfinite(x) or abs(x) > 10.0 for x in data)
        msg = Float64MultiArray()
        msg.data = data
        pub.publish(msg)
        if invalid:
            assert wait_until(lambda: len(rejected) == before + 1, 5.0)
        else:
            assert wait_until(lambda: list(segs[-1].velocity) == data, 5.0)
        assert sim.alive()

    one()
    assert DOMAIN.contains(list(segs[-1].effort), 1e-9)
    # every rejection logged: one by one, or (beyond 20 a second) in a per-second count,
    # which the node writes with its next report
    def logged() -> int:
        counted = sum(int(n) for n in re.findall(r"rejected (\d+) more commands", sim.output))
        return sim.output.count("rejected command:") + counted

    assert wait_until(lambda: logged() >= len(rejected), 10.0)
    assert logged() == len(rejected)


def test_fuzz_parameter_updates(client, fuzz_target) -> None:
    sim, _pub, _rejected, segs = fuzz_target
    refused = [0]
    reasons: list[tuple[str, object, str]] = []

    from rcl_interfaces.srv import GetParameters, SetParameters
    from rclpy.parameter import Parameter

    def set_msg(msg: object) -> object:
        req = SetParameters.Request(parameters=[msg])
        return client.call(SetParameters, "/crawler_sim/set_parameters", req).results[0]

    @FUZZ
    @given(PARAM_NAMES, PARAM_VALUES)
    def one(name: str, value: object) -> None:
        try:
            msg = Parameter(name, value=value).to_parameter_msg()
        except (TypeError, ValueError, AssertionError):
            return  # not expressible as a ROS parameter at all (e.g. mixed lists)
        req = GetParameters.Request(names=[name])
        (old,) = client.call(GetParameters, "/crawler_sim/get_parameters", req).values
        result = set_msg(msg)
        if not result.successful:
            refused[0] += 1
            reasons.append((name, value, result.reason))
            assert result.reason
        else:  # back to the old value (a rate of 1e-3 Hz must not stall the next example)
            msg.value = old
            assert set_msg(msg).successful
        n = len(segs)
        assert wait_until(lambda: len(segs) > n, 5.0) and sim.alive()

    one()
    assert refused[0] > 10
    assert wait_until(lambda: sim.output.count("rejected parameter change") >= refused[0],
                      10.0), reasons
    assert sim.output.count("rejected parameter change") == refused[0], reasons


NODES = {  # test id: (console script, arguments)
    "crawler_sim-wall": ("crawler_sim", ["-p", "rate:=1000.0"]),
    "crawler_sim-sim": ("crawler_sim", ["-p", "clock_mode:=sim", "-p", "real_time_factor:=0.0"]),
    # executor-driven ticks on the EventsExecutor, with the node's own signal handlers
    "crawler_sim-lockstep": ("crawler_sim", ["-p", "clock_mode:=lockstep"]),
    "crawler_gait": ("crawler_gait", ["-p", "segments:=2"]),
    "crawler_recorder": ("crawler_recorder", []),  # output added per test
    "crawler_replay": ("crawler_replay", []),  # bag added per test
}


def signs_of_life(client, script: str) -> list:
    """What ``script`` publishes once it runs: our box of it."""
    from diagnostic_msgs.msg import DiagnosticArray

    if script == "crawler_gait":  # on wall time: its commands, at command_rate
        return client.subscribe(Float64MultiArray, "actuation/eps_rate")
    if script == "crawler_replay":  # the bag's /x
        return client.subscribe(String, "/x")
    return client.subscribe(DiagnosticArray, "/diagnostics")  # a report a second


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("script,args", NODES.values(), ids=NODES.keys())
def test_every_node_shuts_down_cleanly(client, launch, tmp_path: Path, script: str,
                                       args: list[str], sig: int) -> None:
    extra = list(args)
    if script == "crawler_recorder":
        extra += ["-p", f"output:={tmp_path / 'bag'}"]
    if script == "crawler_replay":
        bag = tmp_path / "src"
        from crawler_ros.bag import BagWriter

        w = BagWriter(bag)
        w.add_topic("/x", "std_msgs/msg/String")
        for k in range(100):  # 10 s of messages, so the replay is still playing
            w.write("/x", b"\x00\x01\x00\x00\x02\x00\x00\x00a\x00", k * 100_000_000)
        w.close()
        extra += ["-p", f"bag:={bag}"]
    alive = signs_of_life(client, script)
    node = launch(script, "--ros-args", *extra)
    marker = {"crawler_sim": "crawler_sim:", "crawler_gait": "crawler_gait:",
              "crawler_recorder": "recording to", "crawler_replay": "playing"}[script]
    assert wait_until(lambda: marker in node.output, 30.0), node.output
    # in its stride: it has published since (the signal does not land in its start-up)
    assert wait_until(lambda: len(alive) >= 1, 30.0), node.output
    # a replay stopped before the end of its bag says so, and is not "finished" (rc 0)
    cut_short = {signal.SIGINT: 130, signal.SIGTERM: 143}[sig] if script == "crawler_replay" \
        else 0
    assert node.stop(sig) == cut_short, node.output
    assert "Traceback" not in node.output and "FATAL" not in node.output
    if script == "crawler_recorder":
        assert (tmp_path / "bag" / "metadata.yaml").exists()
