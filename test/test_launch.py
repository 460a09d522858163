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

from crawler_ros.tables import TABLES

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


class Launched:
    """The processes of one launch file, started as ``ros2 launch`` starts them, in ``tmp``."""

    def __init__(self, path: Path, given: dict[str, str], domain: int, tmp: Path) -> None:
        from ros_helpers import ros_env

        self.tmp = tmp
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.logs = []
        for argv in ros2_launch_commands(path, given, tmp):
            ns = next((a[len("__ns:=/"):] for a in argv if a.startswith("__ns:=")), "")
            key = f"{ns}/{Path(argv[0]).name}" if ns else Path(argv[0]).name
            log = open(tmp / f"{key.replace('/', '_')}.out", "w")  # noqa: SIM115 - in stop()
            self.logs.append(log)
            self.procs[key] = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT,
                                               cwd=tmp, env=ros_env(domain, tmp),
                                               start_new_session=True)

    def output(self, key: str) -> str:
        return (self.tmp / f"{key.replace('/', '_')}.out").read_text()

    def stop(self, key: str) -> int:
        """SIGINT, as launch's shutdown sends it; the exit status (bounded wait)."""
        proc = self.procs[key]
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        return proc.wait(30)

    def close(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
        for log in self.logs:
            log.close()


def test_lockstep_launch_runs_as_ros2_launch_would_run_it(client, domain: int,
                                                          tmp_path: Path) -> None:
    """Real nodes over real DDS, started with the launch file's own command lines, paused
    until the recorder listens (the file's recipe for a complete bag): the run plays one
    period, the gait ends it, the bag holds every tick and re-simulates exactly."""
    from readers import read_with_rosbags
    from ros_helpers import wait_until
    from std_srvs.srv import SetBool

    run = Launched(ROOT / "launch" / "lockstep.launch.xml",
                   {"real_time_factor": "0.0", "periods": "1", "start_paused": "true"},
                   domain, tmp_path)
    try:
        assert list(run.procs) == ["crawler_sim", "crawler_gait", "crawler_recorder"]
        # the recorder alone subscribes to state/legs and state/model; it and the gait to /clock
        listening = {"/state/legs": 1, "/state/model": 1, "/clock": 2}
        assert wait_until(lambda: all(client.node.count_subscribers(t) >= n
                                      for t, n in listening.items()), 60.0), \
            run.output("crawler_recorder")
        assert client.call(SetBool, "/crawler_sim/pause", SetBool.Request(data=False)).success
        gait = run.procs["crawler_gait"]
        assert wait_until(lambda: gait.poll() is not None, 90.0), "the gait did not finish"
        assert gait.returncode == 0, run.output("crawler_gait")
        for key in ("crawler_recorder", "crawler_sim"):  # on_exit="shutdown": SIGINT
            assert run.stop(key) == 0, run.output(key)
    finally:
        run.close()
    (bag,) = (tmp_path / "runs").iterdir()  # the recorder's default: a new runs/<time>
    counts = read_with_rosbags(bag)
    assert counts["/state/legs"] >= 2 and counts["/clock"] >= 2, counts
    from crawler_ros.analysis import load_run

    recorded = load_run(bag)
    stamps = {stamp for stamp, *_ in recorded.legs}
    # one period of 3 phases of 0.5 s in ticks of 10 ms of sim time, then the gait's last
    # answer (zero rates, one tick) and time holds: the run ends with the gait
    assert stamps == {k * 10_000_000 for k in range(152)}, sorted(stamps)[-3:]  # every tick
    assert [r for s, _e, r, _t in recorded.segments if s == 1_510_000_000] == [[0.0, 0.0]]
    res = subprocess.run([str(Path(sys.executable).with_name("crawler-ros")), "resim",
                          str(bag)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and "ok" in res.stdout, res.stdout + res.stderr


def test_two_crawlers_launch_walks_both_ways(client, domain: int, tmp_path: Path) -> None:
    """Both namespaced crawlers run side by side (robot1 backward, robot2 forward) and the
    one recorder records both."""
    from geometry_msgs.msg import PointStamped
    from readers import read_with_rosbags
    from ros_helpers import wait_until

    for ns in ("robot1", "robot2"):
        client.subscribe(PointStamped, f"/{ns}/state/centroid")
    run = Launched(ROOT / "launch" / "two_crawlers.launch.xml", {}, domain, tmp_path)
    try:
        def moved(ns: str) -> float:
            box = client.messages[f"/{ns}/state/centroid"]
            with client.lock:
                return box[-1].point.x - box[0].point.x if box else 0.0

        # the recorder finds each crawler's topics once DDS discovery has met both (seconds
        # on a busy machine): the run is judged from then on
        names = [f"recording /{ns}/{topic} " for ns in ("robot1", "robot2")
                 for topic in ("state/legs", "state/segments", "actuation/eps_rate",
                               "gait/phase")]
        assert wait_until(lambda: all(n in run.output("crawler_recorder") for n in names),
                          60.0), run.output("crawler_recorder")
        since = {ns: len(client.messages[f"/{ns}/state/centroid"]) for ns in ("robot1",
                                                                              "robot2")}
        # two periods of each gait (1.5 s each at amplitude 6): -2 and +4.25 per period
        assert wait_until(lambda: moved("robot1") < -2.5 and moved("robot2") > 5.0 and all(
            len(client.messages[f"/{ns}/state/centroid"]) > n + 10 for ns, n in since.items()),
            60.0), (moved("robot1"), moved("robot2"), run.output("crawler_recorder"))
        for key in run.procs:
            assert run.stop(key) == 0, run.output(key)
    finally:
        run.close()
    (bag,) = (tmp_path / "runs").iterdir()
    counts = read_with_rosbags(bag)
    for ns in ("robot1", "robot2"):
        for topic in ("state/legs", "state/segments", "actuation/eps_rate", "gait/phase"):
            assert counts.get(f"/{ns}/{topic}", 0) > 0, (ns, topic, counts)


def test_sim_launch_takes_its_commands_from_the_remapped_topic(client, domain: int,
                                                              tmp_path: Path) -> None:
    from ros_helpers import wait_until
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    segments = client.subscribe(JointState, "/robot7/state/segments")
    pub = client.publisher(Float64MultiArray, "/my_controller/eps_rate")
    run = Launched(ROOT / "launch" / "sim.launch.xml",
                   {"namespace": "robot7", "command_topic": "/my_controller/eps_rate"},
                   domain, tmp_path)
    try:
        assert wait_until(lambda: pub.get_subscription_count() > 0, 30.0), \
            run.output("robot7/crawler_sim")

        def eps_2() -> float:
            with client.lock:
                return segments[-1].position[1] if segments else 0.0

        # the rate we send on our topic is the one the simulator integrates: eps_2 falls
        assert wait_until(lambda: (pub.publish(Float64MultiArray(data=[0.0, -2.0])),
                                   eps_2() < -0.5)[1], 30.0), eps_2()
        assert run.stop("robot7/crawler_sim") == 0, run.output("robot7/crawler_sim")
    finally:
        run.close()


def test_the_simulator_parameter_file_lists_every_parameter() -> None:
    """config/crawler.yaml documents the simulator: every parameter, nothing unknown."""
    (section,) = yaml.safe_load((ROOT / "config" / "crawler.yaml").read_text()).values()
    params = section["ros__parameters"]
    assert set(params) == set(TABLES["crawler_sim"].names())
    for name, value in params.items():
        TABLES["crawler_sim"][name].check(value)
