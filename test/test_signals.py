"""Stop signals (SIGINT, SIGTERM, SIGHUP) and a bad ROS environment, from outside: real
processes of every executable, signalled at each phase of their start-up and while they run.

A phase is reached on a condition, never after a sleep: the program runs under a wrapper
that holds one function of it (an import, ``rclpy.init``, the recorder opening its bag, the
50th state recorded, the plot) and prints ``PHASE``; the test then sends its signal and lets
the function go on. What is asserted: the exit status, the one line that says what happened
(never a traceback), and the files: finished and readable (bags read back by rosbags and
mcap_ros2) or not there.
"""

from __future__ import annotations

import csv
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from crawler_ros.ros_env import environment_problem
from crawler_ros.stopping import signal_name

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable

#: Holds one function of a program (argv[1], ``module:qualified.name``) until the test has
#: sent its signal (a line on stdin), then runs the program (argv[3], ``module:function``)
#: with the rest of argv. argv[2]: ``before`` (hold before the call) or ``after:N:TEXT``
#: (after the N-th call with TEXT as one of its arguments, or any call if TEXT is empty).
#: ``importlib:MODULE`` holds the import of MODULE by importlib.import_module.
WRAPPER = r'''
import importlib, sys

def pause(label):
    print(f"PHASE {label}", flush=True)
    sys.stdin.readline()

where, qual = sys.argv[1].split(":")
when = sys.argv[2]
if where == "importlib":
    real_import = importlib.import_module
    def held_import(name, *a, **k):
        if name == qual:
            pause(name)
        return real_import(name, *a, **k)
    importlib.import_module = held_import
else:
    owner = importlib.import_module(where)
    *path, attr = qual.split(".")
    for p in path:
        owner = getattr(owner, p)
    real = getattr(owner, attr)
    calls = [0]
    def held(*a, **k):
        if when == "before":
            pause(qual)
            return real(*a, **k)
        out = real(*a, **k)
        _, n, text = when.split(":", 2)
        if not text or any(isinstance(x, str) and x == text for x in a):
            calls[0] += 1
            if calls[0] == int(n):
                pause(qual)
        return out
    setattr(owner, attr, held)
module, function = sys.argv[3].split(":")
sys.argv = sys.argv[4:]
sys.exit(getattr(importlib.import_module(module), function)())
'''

DEMO = "crawler_ros.cli.main:main"
NODE = {name: f"crawler_ros.nodes.launcher:{name.removeprefix('crawler_')}" for name in (
    "crawler_sim", "crawler_gait", "crawler_recorder", "crawler_replay", "crawler_foxglove")}
RCLPY_INIT = ("rclpy:init", "before")
BAG_OPEN = ("crawler_ros.bag.writer:BagWriter.__init__", "before")
RUNNING = ("crawler_ros.nodes.recorder_node:CrawlerRecorderNode._record",
           "after:50:/state/legs")


def env_for(domain: int, tmp_path: Path, **extra: str) -> dict[str, str]:
    from ros_helpers import ros_env

    return {**ros_env(domain, tmp_path), "PYTHONPATH": str(ROOT), **extra}


class Held:
    """A program run under WRAPPER, its output (stdout and stderr) in a file."""

    def __init__(self, hook: tuple[str, str], entry: str, argv: list[str], env: dict[str, str],
                 cwd: Path) -> None:
        self.log = cwd / f"held_{len(list(cwd.glob('held_*')))}.out"
        self._out = open(self.log, "w")  # noqa: SIM115 - closed in finish()
        self.proc = subprocess.Popen([PY, "-c", WRAPPER, *hook, entry, *argv],
                                     stdin=subprocess.PIPE, stdout=self._out,
                                     stderr=subprocess.STDOUT, env=env, cwd=cwd,
                                     start_new_session=True)

    @property
    def output(self) -> str:
        return self.log.read_text()

    def reached(self, timeout: float = 120.0) -> bool:
        from ros_helpers import wait_until

        return wait_until(lambda: "PHASE " in self.output or self.proc.poll() is not None,
                          timeout, 0.02) and "PHASE " in self.output

    def signal_and_go(self, sig: int, timeout: float = 120.0) -> int:
        """Send ``sig``, let the held function go on, wait for the end (bounded)."""
        self.proc.send_signal(sig)
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.write(b"go\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            pass  # it ended at the signal itself
        try:
            return self.proc.wait(timeout)
        finally:
            self.finish()

    def finish(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(10)
        if self.proc.stdin is not None:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
        self._out.close()


def said(output: str, *words: str) -> list[str]:
    """The lines of ``output`` holding every one of ``words``."""
    return [line for line in output.splitlines() if all(w in line for w in words)]


def assert_one_line(output: str, *words: str) -> str:
    """Exactly one line says it (with all ``words``), and there is no traceback."""
    assert "Traceback" not in output and "internal error" not in output, output
    lines = said(output, *words)
    assert len(lines) == 1, output
    return lines[0]


def assert_readable_bag(bag: Path) -> dict[str, int]:
    """A finished bag: metadata.yaml, and the same counts from two independent readers."""
    from readers import read_with_mcap_ros2, read_with_rosbags

    assert (bag / "metadata.yaml").is_file(), sorted(p.name for p in bag.iterdir())
    counts = read_with_rosbags(bag)
    assert read_with_mcap_ros2(bag) == counts
    return counts


def leftovers(where: Path, name: str) -> list[str]:
    """Anything of the demo's outputs named ``name`` under ``where`` (temp dirs too)."""
    return sorted(p.name for p in where.iterdir() if p.name.startswith((name, f".{name}")))


# -- a bad ROS environment ---------------------------------------------------------------

@pytest.mark.parametrize(("name", "value", "words"), [
    ("ROS_DOMAIN_ID", "abc", "not an integer in 0..232"),
    ("ROS_DOMAIN_ID", "233", "not an integer in 0..232"),
    ("ROS_DOMAIN_ID", "-1", "not an integer in 0..232"),
    ("ROS_DOMAIN_ID", "7" * 5000, "not an integer in 0..232"),
    ("ROS_AUTOMATIC_DISCOVERY_RANGE", "localhost", "is not one of SUBNET, LOCALHOST"),
    ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ANY", "is not one of SUBNET, LOCALHOST"),
    ("ROS_LOCALHOST_ONLY", "yes", "is not 0 or 1"),
    ("ROS_STATIC_PEERS", "127.0.0.1;a b", "not an address or a host name"),
    ("RMW_IMPLEMENTATION", "rmw_nothing_cpp", "is not installed here"),
])
def test_a_bad_ros_environment_is_named(name: str, value: str, words: str) -> None:
    env = {"AMENT_PREFIX_PATH": sys.prefix, name: value}
    problem = environment_problem(env)
    assert problem is not None and problem.startswith(f"{name}=") and words in problem
    assert len(problem) < 200  # a long value is cut


@pytest.mark.parametrize("env", [
    {}, {"ROS_DOMAIN_ID": ""}, {"ROS_DOMAIN_ID": "0"}, {"ROS_DOMAIN_ID": "232"},
    {"ROS_DOMAIN_ID": " 42 "}, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"},
    {"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}, {"ROS_LOCALHOST_ONLY": "1"},
    {"ROS_STATIC_PEERS": "192.168.0.2;fe80::1%eth0;robot-1.local;"},
    {"RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"},
])
def test_a_good_ros_environment_passes(env: dict[str, str]) -> None:
    assert environment_problem({"AMENT_PREFIX_PATH": sys.prefix, **env}) is None


@pytest.mark.parametrize(("name", "value"), [("ROS_DOMAIN_ID", "abc"),
                                             ("ROS_AUTOMATIC_DISCOVERY_RANGE", "localhost"),
                                             ("RMW_IMPLEMENTATION", "rmw_nothing_cpp")])
def test_a_bad_ros_environment_stops_every_executable_before_anything(
        domain: int, tmp_path: Path, name: str, value: str) -> None:
    """One line, exit 2, and nothing made: no bag, no gait file, no plot."""
    pytest.importorskip("rclpy")
    env = env_for(domain, tmp_path, **{name: value})
    out = tmp_path / "out"
    runs = {
        "demo": [str(Path(PY).with_name("crawler-ros")), "demo", "--output", str(out)],
        "crawler_recorder": [str(Path(PY).with_name("crawler_recorder")), "--ros-args", "-p",
                             f"output:={out}"],
        "crawler_sim": [str(Path(PY).with_name("crawler_sim"))],
    }
    for who, cmd in runs.items():
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env,
                             cwd=tmp_path)
        assert res.returncode == 2, (who, res.stdout, res.stderr)
        assert res.stderr.strip().count("\n") == 0 and f"{name}=" in res.stderr, res.stderr
        assert "Traceback" not in res.stderr + res.stdout
        assert leftovers(tmp_path, "out") == [], who


# -- crawler-ros simulate --------------------------------------------------------------

@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_simulate_stopped_finishes_its_trace_and_says_so(tmp_path: Path, sig: int) -> None:
    """Like Ctrl-C: exit 128 + n, a partial summary, one line naming the trace, which holds
    whole rows up to the state where the run stopped."""
    from ros_helpers import wait_until

    path = tmp_path / "long.yaml"
    path.write_text("crawler:\n  stiffness: [1.0, 1.0]\n  rest_length: [1.0, 1.0]\n"
                    "  friction_forward: 1.0\n  friction_backward: 1.5\n"
                    "schedule:\n  - repeat: 100000000\n    steps: "
                    "[{duration: 1.0, eps_rate: [3.0, -3.0]}, "
                    "{duration: 1.0, eps_rate: [-3.0, 3.0]}]\n")
    trace = tmp_path / "trace.csv"
    proc = subprocess.Popen([str(Path(PY).with_name("crawler-ros")), "simulate", str(path),
                             "--trace", str(trace)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        assert wait_until(lambda: trace.exists() and trace.stat().st_size > 20000
                          or proc.poll() is not None, 60.0)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == 128 + sig, err
    line = assert_one_line(err, "interrupted at t =", signal_name(sig))
    assert f"the trace {trace} holds the run up to there" in line
    assert "(interrupted)" in out
    stopped = float(re.search(r"t = (\S+) s", line).group(1))
    with open(trace, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0][0] == "time" and len(rows) > 100
    assert all(len(r) == len(rows[0]) for r in rows)  # whole rows only
    times = [float(r[0]) for r in rows[1:]]
    assert times == sorted(times) and times[-1] == pytest.approx(stopped, rel=1e-5)


# -- crawler-ros demo ------------------------------------------------------------------

DEMO_CASES = {
    # phase: (hook, signal, what is left)
    "checking": (("crawler_ros.cli.demo:_clear_outputs", "before"), signal.SIGTERM, "none"),
    "rclpy init": (RCLPY_INIT, signal.SIGTERM, "none"),
    "recorder opening its bag": (BAG_OPEN, signal.SIGINT, "none"),
    "running": (RUNNING, signal.SIGTERM, "partial"),
    "running, SIGHUP": (RUNNING, signal.SIGHUP, "partial"),
    "plotting": (("crawler_ros.cli.plot:plot_run", "before"), signal.SIGTERM, "whole"),
}


@pytest.mark.parametrize("phase", list(DEMO_CASES))
def test_demo_stopped_at_every_phase(domain: int, tmp_path: Path, phase: str) -> None:
    pytest.importorskip("rclpy")
    hook, sig, left = DEMO_CASES[phase]
    out = tmp_path / "d"
    run = Held(hook, DEMO, ["crawler-ros", "demo", "--output", str(out)],
               env_for(domain, tmp_path), tmp_path)
    assert run.reached(), run.output
    code = run.signal_and_go(sig)
    output = run.output
    name = signal_name(sig)
    assert code == 128 + sig, output
    if left == "none":
        line = assert_one_line(output, f"interrupted ({name})")
        assert leftovers(tmp_path, "d") == [], output
        assert phase == "checking" or "before the run began: nothing kept" in line
        return
    line = assert_one_line(output, f"interrupted ({name}) at t =")
    assert leftovers(tmp_path, "d") == ["d", "d.gait.yaml"], output  # no plot, no temp dirs
    counts = assert_readable_bag(out)
    states = int(re.search(r"run up to there, (\d+) states", line).group(1))
    assert counts["/state/legs"] == states
    if left == "partial":
        assert 50 <= states < 1202 and line.endswith("; no plot"), line
    else:  # the run was over: the whole bag
        assert states == 1202, line


def test_demo_live_stopped_while_it_waits_for_foxglove(domain: int, tmp_path: Path) -> None:
    """``demo --live`` holds the run for a Foxglove client: SIGTERM then ends it at once,
    one line, nothing kept."""
    pytest.importorskip("rclpy")
    pytest.importorskip("foxglove")
    import socket

    from ros_helpers import wait_until

    with socket.socket() as s:  # a free port on the loopback
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "d"
    log = tmp_path / "live.out"
    with open(log, "w") as f:
        proc = subprocess.Popen([str(Path(PY).with_name("crawler-ros")), "demo", "--live",
                                 "--port", str(port), "--output", str(out)],
                                stdout=f, stderr=subprocess.STDOUT, cwd=tmp_path,
                                env=env_for(domain, tmp_path))
        try:
            assert wait_until(lambda: "for Foxglove to connect" in log.read_text()
                              or proc.poll() is not None, 120.0), log.read_text()
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(60) == 143, log.read_text()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
    assert_one_line(log.read_text(), "interrupted (SIGTERM) before the run began")
    assert leftovers(tmp_path, "d") == []


def test_demo_view_stopped_while_running_keeps_the_bag_and_ends_the_viewer(
        domain: int, tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    pytest.importorskip("rerun")
    out = tmp_path / "d"
    run = Held(RUNNING, DEMO, ["crawler-ros", "demo", "--view", "--view-port", "0",
                               "--output", str(out)], env_for(domain, tmp_path), tmp_path)
    assert run.reached(), run.output
    pid = run.proc.pid
    assert run.signal_and_go(signal.SIGTERM) == 143, run.output
    assert_one_line(run.output, "interrupted (SIGTERM) at t =")
    assert_readable_bag(out)
    # the viewer's processes went with the demo (they are in its session)
    alive = subprocess.run(["pgrep", "-s", str(pid)], capture_output=True, text=True)
    assert alive.stdout.strip() == "", alive.stdout


# -- the demo on a full disk -----------------------------------------------------------

@pytest.fixture
def small_disk(tmp_path: Path):
    """A 2 MiB tmpfs, unmounted afterwards; skipped where it cannot be mounted."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("a small full disk needs root and mount -t tmpfs")
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(disk)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"mount -t tmpfs is not permitted here: {res.stderr.strip()[:100]}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def _fill(disk: Path, leave: int) -> None:
    """Fill ``disk`` up to ``leave`` bytes free."""
    st = os.statvfs(disk)
    with open(disk / "filler", "wb") as f:
        f.write(b"\0" * max(0, st.f_bavail * st.f_frsize - leave))


@pytest.mark.parametrize(("leave", "full", "kept"), [
    (0, "d.gait.yaml", []),  # not even the gait file fits
    (60_000, "d", []),  # the bag (about 285 kB) does not
    (430_000, "d.png", ["d", "d.gait.yaml"]),  # the bag does, the plot (290 kB at 300 dpi) not
])
def test_demo_on_a_full_disk_says_so_and_leaves_nothing_half_made(
        domain: int, tmp_path: Path, small_disk: Path, leave: int, full: str,
        kept: list[str]) -> None:
    pytest.importorskip("rclpy")
    _fill(small_disk, leave)
    out = small_disk / "d"
    res = subprocess.run([str(Path(PY).with_name("crawler-ros")), "demo", "--output", str(out),
                          "--dpi", "300"], capture_output=True, text=True, timeout=300,
                         env=env_for(domain, tmp_path), cwd=tmp_path)
    assert res.returncode == 2, res.stdout + res.stderr
    line = assert_one_line(res.stderr, "crawler-ros: error:")
    assert line.startswith(f"crawler-ros: error: {small_disk / full}: No space left on "
                           "device"), line
    assert "killed" not in line
    assert leftovers(small_disk, "d") == kept, line
    if kept:
        assert f"kept the complete bag {out}" in line
        assert assert_readable_bag(out)["/state/legs"] == 1202


# -- the nodes -------------------------------------------------------------------------

def _node(domain: int, tmp_path: Path, node: str, hook: tuple[str, str],
          *params: str) -> Held:
    args = [node, "--ros-args", *(x for p in params for x in ("-p", p))]
    return Held(hook, NODE[node], args, env_for(domain, tmp_path), tmp_path)


@pytest.mark.parametrize(("hook", "sig"), [
    (("importlib:crawler_ros.nodes.recorder_node", ""), signal.SIGINT),  # before rclpy loads
    (RCLPY_INIT, signal.SIGTERM),
    (BAG_OPEN, signal.SIGTERM),
], ids=["importing", "rclpy init", "opening its bag"])
def test_recorder_stopped_during_start_up(domain: int, tmp_path: Path, hook: tuple[str, str],
                                          sig: int) -> None:
    """Before it is built: one line, 128 + n, no bag. While it is being built (its bag being
    opened): it is finished first, then stopped as a recorder is, its bag closed and
    readable, its summary the one line, 0."""
    pytest.importorskip("rclpy")
    bag = tmp_path / "bag"
    rec = _node(domain, tmp_path, "crawler_recorder", hook, f"output:={bag}")
    assert rec.reached(), rec.output
    code = rec.signal_and_go(sig)
    if hook is BAG_OPEN:
        assert code == 0, rec.output
        assert assert_readable_bag(bag) == {}
        assert_one_line(rec.output, f"[crawler_recorder] recorded 0 of 0 received messages on "
                                    f"1 topics to {bag}")
        assert said(rec.output, "stopped by") == []
    else:
        assert code == 128 + sig, rec.output
        assert_one_line(rec.output, f"stopped by {signal_name(sig)} during start-up")
        assert not bag.exists()


@pytest.mark.parametrize("node", ["crawler_sim", "crawler_gait", "crawler_recorder",
                                  "crawler_replay", "crawler_foxglove"])
def test_every_node_stopped_during_rclpy_init(domain: int, tmp_path: Path, node: str) -> None:
    """The shared runner: SIGTERM while rclpy starts is one line and 143, nothing built."""
    pytest.importorskip("rclpy")
    if node == "crawler_foxglove":
        pytest.importorskip("foxglove")
    params = {"crawler_replay": [f"bag:={ROOT / 'test' / 'data' / 'golden'}"],
              "crawler_recorder": [f"output:={tmp_path / 'bag'}"],
              "crawler_foxglove": ["port:=0"]}.get(node, [])
    run = _node(domain, tmp_path, node, RCLPY_INIT, *params)
    assert run.reached(), run.output
    assert run.signal_and_go(signal.SIGTERM) == 143, run.output
    assert_one_line(run.output, f"[{node}] stopped by SIGTERM during start-up")
    assert not (tmp_path / "bag").exists()


@pytest.mark.parametrize(("node", "params", "code", "words"), [
    ("crawler_sim", [], 0, "[crawler_sim] "),  # its summary: ticks, published, commands
    ("crawler_gait", ["use_sim_time:=true", "segments:=2"], 0, None),  # endless: no line
    ("crawler_gait", ["use_sim_time:=true", "segments:=2", "periods:=2"], 143,
     "[crawler_gait] stopped by SIGTERM: backward (2 period(s)) cut short before its "
     "first command"),
    ("crawler_foxglove", ["port:=0"], 0, None),
])
def test_nodes_stopped_while_they_run(domain: int, tmp_path: Path, node: str,
                                      params: list[str], code: int, words: str | None) -> None:
    """A node a signal stops ends normally (0); one whose work has an end and was cut short
    says so in one line, 143. Never a traceback."""
    pytest.importorskip("rclpy")
    if node == "crawler_foxglove":
        pytest.importorskip("foxglove")
    # held once the executor has spun the node three times: it is up
    run = _node(domain, tmp_path, node,
                ("rclpy.executors:SingleThreadedExecutor.spin_once", "after:3:"), *params)
    assert run.reached(), run.output
    assert run.signal_and_go(signal.SIGTERM) == code, run.output
    assert "Traceback" not in run.output
    if words is not None:
        assert_one_line(run.output, words)
    else:
        assert said(run.output, "stopped by") == [], run.output
