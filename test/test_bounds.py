"""Bounds of the node parameters (every duration and rate fits int64 nanoseconds), names that
are none of a node's parameters, and ``--version`` on every node.

The table tests need no ROS; the node tests start the real console scripts."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

from crawler_ros import __version__, timebase
from crawler_ros.control.open_loop import PhaseTable
from crawler_ros.model.strategies import gait_steps
from crawler_ros.parameters import ConfigError, Kind, Param, Unit
from crawler_ros.sim.config import SimConfig
from crawler_ros.tables import GAIT, SIM, TABLES

if TYPE_CHECKING:
    from ros_helpers import Client, NodeProcess

BIN = Path(sys.executable).parent
CONVERT = {Unit.SECONDS: timebase.to_ns, Unit.HERTZ: timebase.period_ns}
NUMBERS = [(t.node, p) for t in TABLES.values() for p in t
           if p.kind in (Kind.DOUBLE, Kind.INTEGER)]
WITH_UNIT = [(node, p) for node, p in NUMBERS if p.unit is not Unit.NONE]


def ids(items: list[tuple[str, Param]]) -> list[str]:
    return [f"{node}.{p.name}" for node, p in items]


def extremes(p: Param) -> list[float]:
    """The smallest and largest values the parameter accepts (and its 'off' value)."""
    assert p.low is not None and p.high is not None
    low = math.nextafter(p.low, math.inf) if p.low_open else p.low
    return [low, p.high, *([p.off] if p.off is not None else [])]


# -- every number is bounded; durations and rates by what int64 nanoseconds hold -------------

@pytest.mark.parametrize(("node", "param"), NUMBERS, ids=ids(NUMBERS))
def test_every_number_parameter_has_finite_bounds(node: str, param: Param) -> None:
    assert param.low is not None and param.high is not None, f"{node}.{param.name}"
    assert math.isfinite(param.low) and math.isfinite(param.high)
    assert abs(param.high) <= timebase.MAX_NS and abs(param.low) <= timebase.MAX_NS
    above = int(param.high) + 1 if param.kind is Kind.INTEGER else \
        math.nextafter(param.high, math.inf)
    for v in (above, 1e300, -1e300):
        value = int(v) if param.kind is Kind.INTEGER else v
        with pytest.raises(ConfigError, match=re.escape(param.name)):
            param.check(value)


@pytest.mark.parametrize(("node", "param"), NUMBERS, ids=ids(NUMBERS))
def test_durations_and_rates_say_so_with_a_unit(node: str, param: Param) -> None:
    """A parameter described in seconds or Hz is converted by timebase: it has the unit."""
    timed = re.search(r"\bseconds?\b|\bHz\b", param.description)
    assert (param.unit is not Unit.NONE) == bool(timed), f"{node}.{param.name}"


@pytest.mark.parametrize(("node", "param"), WITH_UNIT, ids=ids(WITH_UNIT))
def test_extreme_accepted_durations_and_rates_convert_to_int64_ns(node: str,
                                                                   param: Param) -> None:
    for v in extremes(param):
        assert param.check(v) == v
        if v == param.off:
            continue  # 'off' is never converted (0 Hz: no timer)
        ns = CONVERT[param.unit](v)
        assert isinstance(ns, int) and 0 <= ns <= timebase.MAX_NS, (v, ns)
        assert v == 0 or ns >= 1, (v, ns)
        # a stamp far in the future plus this duration still fits
        assert timebase.to_ns(timebase.MAX_SECONDS) + ns <= timebase.MAX_NS


@pytest.mark.parametrize(("unit", "bounds"), [
    (Unit.SECONDS, {"low": 0.0, "high": 1e12}),  # beyond int64 nanoseconds
    (Unit.SECONDS, {"low": 0.0, "low_open": True}),  # 1e-300 s would be 0 ns
    (Unit.SECONDS, {"low": 1e-12}),
    (Unit.HERTZ, {"low": 0.0}),  # 0 Hz has no period: off=0.0 says "0 = never"
    (Unit.HERTZ, {"low": 1.0, "high": 1e10}),  # a period below 1 ns
])
def test_a_unit_bound_outside_int64_ns_is_a_definition_error(unit: Unit,
                                                              bounds: dict[str, object]
                                                              ) -> None:
    with pytest.raises(ValueError, match="int64"):
        Param("x", Kind.DOUBLE, 1.0, "a time", unit=unit, **bounds)  # type: ignore[arg-type]


def test_the_simulator_periods_fit_at_every_extreme() -> None:
    """rate x real_time_factor is the wall tick rate: its period fits too."""
    for rate in extremes(SIM["rate"]):
        for rtf in extremes(SIM["real_time_factor"]):
            for markers in extremes(SIM["marker_rate"]):
                for mode in ("wall", "sim", "lockstep"):
                    cfg = SimConfig.from_values({"rate": rate, "real_time_factor": rtf,
                                                 "marker_rate": markers, "clock_mode": mode})
                    for ns in (cfg.period_ns, cfg.pace_ns, cfg.marker_ns):
                        assert 0 <= ns <= timebase.MAX_NS


def test_the_gait_converts_its_extreme_phases() -> None:
    for amplitude in extremes(GAIT["amplitude"]):
        for tau in extremes(GAIT["phase_duration"]):
            table = PhaseTable(gait_steps("backward", amplitude, tau, 2),
                               int(GAIT["periods"].high))  # type: ignore[arg-type]
            assert 0 < table.period_ns <= timebase.MAX_NS
            assert table.at(table.period_ns * 3 + 1) is not None


def test_a_gait_files_phases_must_fit_int64_ns_too() -> None:
    """Phases from a gait file are converted like phase_duration: refused beyond it."""
    from crawler_ros.model import ModelError, Step

    PhaseTable([Step(timebase.MAX_SECONDS, (1.0, 0.0))] * 9)  # 9e18 ns: fits
    for steps, words in (([Step(1e300, (1.0, 0.0))], "phases[0].duration: must be <= 1e+09"),
                         ([Step(timebase.MAX_SECONDS, (1.0, 0.0))] * 10, "int64")):
        with pytest.raises(ModelError, match=re.escape(words)):
            PhaseTable(steps)


def test_a_gait_file_of_1e300_seconds_is_one_line(env: dict[str, str], tmp_path: Path) -> None:
    f = tmp_path / "gait.yaml"
    f.write_text("- {duration: 1.0e300, eps_rate: [0.0, 1.0]}\n")
    line = one_fatal_line(run("crawler_gait", "--ros-args", "-p", "gait:=file", "-p",
                              f"gait_file:={f}", "-p", "segments:=2", env=env))
    assert "gait.phases[0].duration: must be <= 1e+09 s" in line, line


# -- the nodes: refused in one line, or started and stopped cleanly --------------------------

def one_fatal_line(out: subprocess.CompletedProcess[str]) -> str:
    assert out.returncode == 2, (out.returncode, out.stdout, out.stderr)
    text = out.stdout + out.stderr
    assert "Traceback" not in text, text
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 1, text
    return lines[0]


def run(script: str, *args: str, env: dict[str, str], timeout: float = 60.0
        ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(BIN / script), *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


@pytest.fixture
def env(domain: int, tmp_path: Path) -> dict[str, str]:
    pytest.importorskip("rclpy")
    from ros_helpers import ros_env

    return ros_env(domain, tmp_path)


@pytest.mark.parametrize(("script", "name"), [
    ("crawler_recorder", "split_duration"), ("crawler_replay", "start_offset"),
    ("crawler_gait", "phase_duration"), ("crawler_sim", "marker_rate"),
    ("crawler_sim", "real_time_factor"), ("crawler_foxglove", "scene_rate")])
@pytest.mark.parametrize("value", ["1e300", "1e-300"])
def test_an_overflowing_duration_or_rate_is_one_line(env: dict[str, str], tmp_path: Path,
                                                     script: str, name: str,
                                                     value: str) -> None:
    if value == "1e-300" and name in ("split_duration", "start_offset"):
        value = "-1e-300"  # 1e-300 s is a valid duration (0 ns); below 0 is not
    line = one_fatal_line(run(script, "--ros-args", "-p", f"{name}:={value}",
                              "-p", f"output:={tmp_path / 'bag'}", env=env)
                          if script == "crawler_recorder" else
                          run(script, "--ros-args", "-p", f"{name}:={value}", env=env))
    assert line.startswith(f"[FATAL] {script}: invalid parameters: parameter '{name}'"), line
    assert not (tmp_path / "bag").exists()


READY = {"crawler_recorder": "recording to ", "crawler_gait": "crawler_gait: backward, on",
         "crawler_sim": "crawler_sim: N=2"}


@pytest.mark.parametrize(("script", "args"), [
    ("crawler_recorder", ["-p", "split_duration:=1e9", "-p", "flush_period:=3600.0",
                          "-p", "discovery_period:=3600.0"]),
    ("crawler_gait", ["-p", "phase_duration:=1e9", "-p", "segments:=2",
                      "-p", "amplitude:=1e9", "-p", f"periods:={10**15}"]),
    ("crawler_gait", ["-p", "phase_duration:=1e-9", "-p", "segments:=2",
                      "-p", "command_rate:=1e5"]),
    ("crawler_sim", ["-p", "rate:=0.001", "-p", "marker_rate:=0.001",
                     "-p", "command_timeout:=3600.0"]),
    ("crawler_sim", ["-p", "rate:=1000000.0", "-p", "clock_mode:=sim",
                     "-p", "real_time_factor:=1e-6", "-p", "lockstep_timeout:=3600.0"]),
])
def test_the_largest_accepted_values_run(client, launch, tmp_path: Path, script: str,
                                         args: list[str]) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from ros_helpers import wait_until
    from std_msgs.msg import Float64MultiArray

    if script == "crawler_recorder":
        args = [*args, "-p", f"output:={tmp_path / 'bag'}"]
    # what the node publishes once it spins (a SIGINT before that is start-up's business)
    heard = client.subscribe(Float64MultiArray, "actuation/eps_rate") if script == \
        "crawler_gait" else client.subscribe(DiagnosticArray, "/diagnostics")
    node = launch(script, "--ros-args", *args)
    assert wait_until(lambda: (READY[script] in node.output and len(heard) > 0)
                      or not node.alive(), 60.0), node.output
    assert node.alive(), node.output
    # a finite gait stopped before its end says so and exits 130 (docs/simulator.md)
    cut_short = script == "crawler_gait" and any(a.startswith("periods:=") for a in args)
    assert node.stop() == (130 if cut_short else 0), node.output
    assert "Traceback" not in node.output and "FATAL" not in node.output, node.output


def test_replay_from_the_largest_offset(launch, tmp_path: Path) -> None:
    from ros_helpers import wait_until

    from crawler_ros.bag import BagWriter, QosProfile

    w = BagWriter(tmp_path / "run")
    w.add_topic("/tick", "std_msgs/msg/String", [QosProfile()])
    for k in range(5):  # std_msgs/String "m": CDR header, length 2, "m\0", padding
        w.write("/tick", b"\x00\x01\x00\x00\x02\x00\x00\x00m\x00\x00\x00",
                1_000_000_000 + k * 10_000_000)
    w.close()
    node = launch("crawler_replay", "--ros-args", "-p", f"bag:={tmp_path / 'run'}",
                  "-p", "start_offset:=1e9", "-p", "match_timeout:=0.0")
    assert wait_until(lambda: not node.alive(), 60.0), node.output
    assert node.stop() == 0, node.output  # the offset is clamped into the bag: its end
    assert "Traceback" not in node.output and "replay finished" in node.output, node.output


# -- names that are none of the node's parameters ---------------------------------------------

TYPOS = [("crawler_sim", "rat", "rate"), ("crawler_gait", "amplitud", "amplitude"),
         ("crawler_recorder", "topic", "topics"), ("crawler_replay", "bags", "bag"),
         ("crawler_foxglove", "prt", "port")]


@pytest.mark.parametrize(("script", "typo", "meant"), TYPOS)
def test_a_typo_on_the_command_line_is_refused_naming_the_closest(
        env: dict[str, str], script: str, typo: str, meant: str) -> None:
    line = one_fatal_line(run(script, "--ros-args", "-p", f"{typo}:=10", env=env))
    assert f"parameter '{typo}': not a parameter of {script}" in line, line
    assert f"did you mean '{meant}'?" in line, line


def test_several_typos_are_one_line(env: dict[str, str]) -> None:
    line = one_fatal_line(run("crawler_sim", "--ros-args", "-p", "rat:=10", "-p",
                              "zzz_qqq:=1", "-p", "x" * 5000 + ":=1", env=env))
    assert "'rat'" in line and "'zzz_qqq'" in line and len(line) < 1000, line


def spinning(client: Client, node: NodeProcess) -> bool:
    """The simulator has started and spins (its /diagnostics came), or it has ended."""
    from diagnostic_msgs.msg import DiagnosticArray

    heard = client.messages.get("/diagnostics")
    if heard is None:
        heard = client.subscribe(DiagnosticArray, "/diagnostics")
    return not node.alive() or ("crawler_sim: N=" in node.output and len(heard) > 0)


@pytest.mark.parametrize("section", ["crawler_sim", "/robot7/crawler_sim",
                                     "/**/crawler_sim", "/*/crawler_sim"])
def test_a_typo_in_the_nodes_own_section_is_refused(env: dict[str, str], tmp_path: Path,
                                                    section: str) -> None:
    f = tmp_path / "params.yaml"
    f.write_text(f"{section}:\n  ros__parameters:\n    friction_backwards: [1.5]\n"
                 "    rate: 50.0\n")
    line = one_fatal_line(run("crawler_sim", "--ros-args", "--params-file", str(f), "-r",
                              "__ns:=/robot7" if section != "crawler_sim" else "__ns:=/",
                              env=env))
    assert "parameter 'friction_backwards': not a parameter of crawler_sim" in line, line
    assert "did you mean 'friction_backward'?" in line


def test_a_nested_own_section_and_dotted_names(env: dict[str, str], tmp_path: Path) -> None:
    f = tmp_path / "params.yaml"
    f.write_text("robot7:\n  crawler_sim:\n    ros__parameters:\n"
                 "      clock:\n        mode: sim\n")
    line = one_fatal_line(run("crawler_sim", "--ros-args", "--params-file", str(f), "-r",
                              "__ns:=/robot7", env=env))
    assert "parameter 'clock.mode'" in line and "'clock_mode'" in line, line


def test_a_shared_section_may_hold_other_nodes_parameters(client, launch,
                                                         tmp_path: Path) -> None:
    """``/**`` gives the gait's parameters to the simulator too: not an error; a name that
    no crawler_ros node has is warned about, once, and the node runs."""
    from ros_helpers import wait_until

    f = tmp_path / "params.yaml"
    f.write_text("/**:\n  ros__parameters:\n    gait: forward\n    amplitude: 3.0\n"
                 "    use_sim_tme: true\n    rate: 40.0\n"
                 "crawler_gait:\n  ros__parameters:\n    amplitud: 3.0\n")
    node = launch("crawler_sim", "--ros-args", "--params-file", str(f))
    assert wait_until(lambda: spinning(client, node), 30.0), node.output
    assert node.alive(), node.output
    assert node.stop() == 0
    warnings = [line for line in node.output.splitlines() if "ignoring" in line]
    assert len(warnings) == 1 and "'use_sim_tme'" in warnings[0], node.output
    assert "did you mean 'use_sim_time'?" in warnings[0]
    assert "gait" not in warnings[0] and "amplitud" not in node.output


def test_a_section_for_another_node_is_not_this_nodes(client, launch, tmp_path: Path) -> None:
    from ros_helpers import wait_until

    f = tmp_path / "params.yaml"
    f.write_text("/**/crawler_gait:\n  ros__parameters:\n    amplitud: 3.0\n"
                 "/robot9/crawler_sim:\n  ros__parameters:\n    rat: 3.0\n")
    node = launch("crawler_sim", "--ros-args", "--params-file", str(f), "-p", "rate:=40.0")
    assert wait_until(lambda: spinning(client, node), 30.0), node.output
    assert node.alive(), node.output
    assert node.stop() == 0 and "FATAL" not in node.output and "ignoring" not in node.output


# -- --version ------------------------------------------------------------------------------

@pytest.mark.parametrize("script", sorted(TABLES))
def test_every_node_has_version_and_says_so_in_its_help(script: str) -> None:
    out = subprocess.run([str(BIN / script), "--version"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0 and out.stdout == f"{script} {__version__}\n", out
    assert out.stderr == ""
    text = subprocess.run([str(BIN / script), "--help"], capture_output=True, text=True,
                          timeout=60).stdout
    assert "--version" in text.splitlines()[1]


# -- the test suite's ROS domains: CRAWLER_ROS_DOMAINS ---------------------------------------

@pytest.mark.parametrize(("text", "expected"), [
    ("", range(10, 100)), ("10-99", range(10, 100)), (" 150 - 151 ", range(150, 152)),
    ("7", range(7, 8)), ("0-232", range(0, 233))])
def test_the_domain_range_is_read_from_the_environment(text: str, expected: range) -> None:
    from crawler_ros.ros_env import domain_range

    assert domain_range(text) == expected


@pytest.mark.parametrize("text", ["abc", "99-10", "10-233", "-5", "10-", "1e2-3", "10-99-3",
                                  "\u00b2-9", "9" * 100, "10,20"])
def test_a_bad_domain_range_is_one_line(text: str) -> None:
    from crawler_ros.ros_env import DomainRangeError, domain_range

    with pytest.raises(DomainRangeError) as e:
        domain_range(text)
    assert str(e.value).startswith("CRAWLER_ROS_DOMAINS=") and "\n" not in str(e.value)
    assert len(str(e.value)) < 200


def test_domains_come_from_the_range_and_run_out_in_one_line(tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch
                                                             ) -> None:
    from crawler_ros.ros_env import Domain

    monkeypatch.setenv("CRAWLER_ROS_DOMAINS", "150-151")
    a, b = Domain(lock_dir=tmp_path), Domain(lock_dir=tmp_path)
    try:
        assert {a.id, b.id} == {150, 151}
        with pytest.raises(RuntimeError, match=r"no free ROS_DOMAIN_ID in 150\.\.151"):
            Domain(lock_dir=tmp_path)
    finally:
        a.close()
        b.close()


def test_the_suite_refuses_a_bad_range_in_one_line() -> None:
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "test/test_bounds.py", "-k", "version"], capture_output=True,
                         text=True, timeout=120, cwd=root,
                         env={**os.environ, "CRAWLER_ROS_DOMAINS": "ten-99"})
    assert out.returncode == 4, (out.returncode, out.stdout, out.stderr)
    lines = [x for x in (out.stdout + out.stderr).splitlines() if x.strip()]
    assert lines == ["ERROR: CRAWLER_ROS_DOMAINS='ten-99': expected LOW-HIGH, domain IDs in "
                     "0..232 with LOW <= HIGH (e.g. 10-99)"], lines
