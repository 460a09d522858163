"""The launch files in launch/ against what our nodes declare (no ROS install needed).

``ros2 launch`` is not on PyPI, so the files are XML and this test reads them with the
standard library, resolving ``$(var ...)`` and ``$(find-pkg-share crawler_ros)`` itself. It
checks what would make a launch fail or misbehave: the package and executables exist as our
console scripts, every parameter is one the node declares (from the node's parameter table,
the one the node declares from) with a value of the declared type, as launch_ros would type
it (YAML), every remapping names a real topic of that node, and every parameter file exists
and names only declared parameters.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from crawler_ros.nodes.tables import TABLES

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((ROOT / "launch").glob("*.launch.xml"))
#: Parameters rclpy declares in every node.
BUILT_IN = {"use_sim_time"}
#: Elements and attributes of the ROS 2 XML launch format these files may use.
ELEMENTS = {"launch": set(), "arg": {"name", "default", "description"},
            "node": {"pkg", "exec", "name", "namespace", "output", "if", "unless", "on_exit"},
            "param": {"name", "value", "from"}, "remap": {"from", "to"}}


def console_scripts() -> set[str]:
    text = (ROOT / "setup.py").read_text()
    return set(re.findall(r'"([\w-]+) = crawler_ros\.[\w.]+:\w+"', text))


def substitute(text: str, args: dict[str, str]) -> str:
    """``$(var x)`` with the argument's default, ``$(find-pkg-share crawler_ros)`` -> the tree
    (the installed share/crawler_ros holds config/ and launch/ as they are here)."""
    def one(m: re.Match[str]) -> str:
        kind, _, rest = m.group(1).partition(" ")
        if kind == "var":
            assert rest in args, f"$(var {rest}) is not a declared <arg>"
            return args[rest]
        if kind == "find-pkg-share":
            assert rest == "crawler_ros", f"find-pkg-share of another package: {rest}"
            return str(ROOT)
        raise AssertionError(f"substitution not understood here: $({m.group(1)})")

    return re.sub(r"\$\(([^)]*)\)", one, text)


def launch_value(text: str) -> object:
    """A ``<param value=...>`` as launch_ros types it: YAML, non-empty, uniform sequences."""
    value = yaml.safe_load(text)
    assert value is not None and value != [], f"launch_ros refuses the empty value {text!r}"
    if isinstance(value, list):
        assert len({type(v) for v in value}) == 1, f"mixed types in {text!r}"
    assert isinstance(value, (bool, int, float, str, list)), text
    return value


def topics_of(node: str) -> set[str]:
    """The relative or absolute topic names the node publishes or subscribes."""
    return {i.name for i in TABLES[node].interfaces if i.role in ("pub", "sub")}


def nodes_of(path: Path, given: dict[str, str] | None = None) -> list[dict[str, object]]:
    """The nodes of a launch file with their arguments' defaults (or ``given`` values)."""
    given = given or {}
    root = ET.parse(path).getroot()
    assert root.tag == "launch"
    args: dict[str, str] = {}
    nodes = []
    for el in root.iter():
        assert el.tag in ELEMENTS, f"{path.name}: <{el.tag}>"
        assert set(el.attrib) <= ELEMENTS[el.tag], f"{path.name}: <{el.tag}> {el.attrib}"
    for el in root:
        if el.tag == "arg":
            assert el.get("description"), f"{path.name}: arg {el.get('name')} undocumented"
            name = el.get("name", "")
            args[name] = given.get(name, substitute(el.get("default", ""), args))
        elif el.tag == "node":
            params: dict[str, object] = {}
            files = []
            for p in el.findall("param"):
                if p.get("from") is not None:
                    files.append(Path(substitute(p.get("from"), args)))  # type: ignore[arg-type]
                else:
                    params[p.get("name")] = launch_value(  # type: ignore[index]
                        substitute(p.get("value"), args))  # type: ignore[arg-type]
            nodes.append({
                "pkg": el.get("pkg"), "exec": el.get("exec"), "name": el.get("name"),
                "namespace": substitute(el.get("namespace", ""), args).strip("/"),
                "condition": substitute(el.get("if", "true"), args), "params": params,
                "on_exit": el.get("on_exit"),
                "files": files, "remaps": [(r.get("from"), substitute(r.get("to"), args))
                                           for r in el.findall("remap")]})
        else:
            raise AssertionError(f"{path.name}: <{el.tag}> at the top level")
    return nodes


def test_the_three_launch_files_exist() -> None:
    assert {p.name for p in LAUNCH_FILES} == {"sim.launch.xml", "lockstep.launch.xml",
                                              "two_crawlers.launch.xml"}


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_matches_the_nodes(path: Path) -> None:
    scripts = console_scripts()
    nodes = nodes_of(path)
    assert nodes, path.name
    for node in nodes:
        assert node["pkg"] == "crawler_ros"
        exe = node["exec"]
        assert exe in scripts and exe in TABLES, f"{path.name}: {exe} is not one of our nodes"
        table = TABLES[exe]  # type: ignore[index]
        assert node["name"] == table.node  # the name the parameter files and docs use
        assert node["condition"] in ("true", "false")
        for name, value in node["params"].items():  # type: ignore[attr-defined]
            assert name in BUILT_IN or name in table.names(), \
                f"{path.name}: {exe} declares no parameter {name!r}"
            if name in table.names():
                table[name].check(value)  # the value launch_ros hands over is accepted
        for file in node["files"]:  # type: ignore[attr-defined]
            assert file.is_file(), f"{path.name}: {file}"
            for section in yaml.safe_load(file.read_text()).values():
                for name in section["ros__parameters"]:
                    assert name in BUILT_IN or name in table.names(), f"{file.name}: {name}"
        for src, dest in node["remaps"]:  # type: ignore[attr-defined]
            assert src in topics_of(exe), f"{path.name}: {exe} has no topic {src!r} to remap"  # type: ignore[arg-type]
            assert dest and not dest.endswith("/"), (src, dest)


def test_lockstep_launch_is_the_demo() -> None:
    nodes = {n["exec"]: n for n in nodes_of(ROOT / "launch" / "lockstep.launch.xml")}
    assert set(nodes) == {"crawler_sim", "crawler_gait", "crawler_recorder"}
    assert nodes["crawler_sim"]["params"]["clock_mode"] == "lockstep"  # type: ignore[index]
    assert "use_sim_time" not in nodes["crawler_sim"]["params"]  # it publishes /clock
    for follower in ("crawler_gait", "crawler_recorder"):  # they live on the sim's clock
        assert nodes[follower]["params"]["use_sim_time"] is True  # type: ignore[index]
    # a finite gait ends the run (launch_ros accepts only "shutdown" here)
    assert nodes["crawler_gait"]["on_exit"] == "shutdown"
    assert nodes["crawler_gait"]["params"]["periods"] >= 1  # type: ignore[index, operator]


def test_two_crawlers_have_their_own_namespaces_and_one_recorder_takes_both() -> None:
    nodes = nodes_of(ROOT / "launch" / "two_crawlers.launch.xml")
    crawlers = {(n["namespace"], n["exec"]) for n in nodes if n["exec"] != "crawler_recorder"}
    assert crawlers == {(ns, exe) for ns in ("robot1", "robot2")
                        for exe in ("crawler_sim", "crawler_gait")}
    for n in nodes:  # one /clock per domain: two simulators stay off the sim clock modes
        assert n["params"].get("clock_mode", "wall") == "wall"  # type: ignore[attr-defined]
        assert n["params"].get("use_sim_time", False) is False  # type: ignore[attr-defined]
    (recorder,) = [n for n in nodes if n["exec"] == "crawler_recorder"]
    regex = re.compile(recorder["params"]["regex"])  # type: ignore[index]
    ours = {t for exe in ("crawler_sim", "crawler_gait") for t in topics_of(exe)
            if not t.startswith("/")}
    for ns in ("robot1", "robot2"):  # every topic of both crawlers is recorded ...
        for topic in ours:
            name = f"/{ns}/{topic.replace('~', 'crawler_sim')}"
            assert regex.search(name), name
    assert not regex.search("/robot3/state/legs") and not regex.search("/rosout")  # ... only


def ros2_launch_commands(path: Path, given: dict[str, str], tmp: Path) -> list[list[str]]:
    """The command lines ``ros2 launch`` would run for ``path``: launch_ros passes the name,
    the namespace, each parameter file in order, then the ``<param name=...>`` values as one
    more file, then the remaps."""
    commands = []
    for k, n in enumerate(nodes_of(path, given)):
        if n["condition"] != "true":
            continue
        extra = tmp / f"launch_params_{k}.yaml"
        extra.write_text(yaml.safe_dump({"/**": {"ros__parameters": n["params"]}}))
        argv = [str(Path(sys.executable).with_name(str(n["exec"]))), "--ros-args",
                "-r", f"__node:={n['name']}"]
        if n["namespace"]:
            argv += ["-r", f"__ns:=/{n['namespace']}"]
        for f in [*n["files"], extra]:  # type: ignore[misc]
            argv += ["--params-file", str(f)]
        for src, dest in n["remaps"]:  # type: ignore[attr-defined]
            argv += ["-r", f"{src}:={dest}"]
        commands.append(argv)
    return commands


def test_lockstep_launch_runs_as_ros2_launch_would_run_it(domain: int, tmp_path: Path) -> None:
    """Real nodes over real DDS, started with the launch file's own command lines: the run
    plays one period, the gait ends it, the recorder's bag is complete and re-simulates."""
    pytest.importorskip("rclpy")
    from ros_helpers import ros_env, wait_until
    from test_recorder import read_with_rosbags

    commands = ros2_launch_commands(ROOT / "launch" / "lockstep.launch.xml",
                                    {"real_time_factor": "0.0", "periods": "1"}, tmp_path)
    assert [Path(c[0]).name for c in commands] == ["crawler_sim", "crawler_gait",
                                                  "crawler_recorder"]
    logs = {Path(c[0]).name: open(tmp_path / f"{Path(c[0]).name}.out", "w") for c in commands}
    procs = {Path(c[0]).name: subprocess.Popen(
        c, stdout=logs[Path(c[0]).name], stderr=subprocess.STDOUT, cwd=tmp_path,
        env=ros_env(domain, tmp_path), start_new_session=True) for c in commands}
    try:
        gait = procs["crawler_gait"]
        assert wait_until(lambda: gait.poll() is not None, 90.0), "the gait did not finish"
        assert gait.returncode == 0, (tmp_path / "crawler_gait.out").read_text()
        for name in ("crawler_recorder", "crawler_sim"):  # on_exit="shutdown": SIGINT
            procs[name].send_signal(signal.SIGINT)
            assert procs[name].wait(30) == 0, (tmp_path / f"{name}.out").read_text()
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(10)
        for f in logs.values():
            f.close()
    (bag,) = (tmp_path / "runs").iterdir()  # the recorder's default: a new runs/<time>
    counts = read_with_rosbags(bag)
    assert counts["/state/legs"] >= 2 and counts["/clock"] >= 2, counts
    from crawler_ros.analysis import load_run

    run = load_run(bag)
    stamps = {stamp for stamp, *_ in run.legs}
    # one period of 3 phases of 0.5 s in ticks of 10 ms of sim time, then the gait's last
    # answer (zero rates, one tick) and time holds: the run ends with the gait
    assert 1_500_000_000 in stamps and max(stamps) == 1_510_000_000, sorted(stamps)[-3:]
    assert all(s % 10_000_000 == 0 for s in stamps)
    assert [r for s, _e, r, _t in run.segments if s == 1_510_000_000] == [[0.0, 0.0]]
    res = subprocess.run([str(Path(sys.executable).with_name("crawler-ros")), "resim",
                          str(bag)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and "ok" in res.stdout, res.stdout + res.stderr
