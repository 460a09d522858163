"""The standard interface packages of the pip path: ``crawler-ros build-interfaces``.

``make`` builds them into the venv (its stamp runs build-interfaces). The tests that need them
fail under ``make test`` (CRAWLER_ROS_REQUIRE_INTERFACES=1) with the one line that builds
them, and skip with that line elsewhere. ROS runs in real processes on a domain of the test's
own; nothing here changes the venv.
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from crawler_ros.interfaces import PACKAGES, missing
from crawler_ros.interfaces import build as b

PREFIX = Path(sys.prefix)
CRAWLER_ROS = Path(sys.executable).with_name("crawler-ros")

#: RIHS01 type hashes of upstream's definitions. Those of the five services and two actions
#: and of TFMessage are upstream's recorded values. The others were computed once
#: (2026-12-17) from upstream's own files -- simulation_interfaces at tag 1.5.1 (= 2.1.0 for
#: these files), control_msgs at tag 5.8.0 (branch jazzy), tf2_msgs of geometry2's jazzy
#: branch (0.36.4) -- with the ROS wheels' tools, no cmake: rosidl_adapter.convert_to_idl
#: (.msg/.srv/.action -> .idl), then rosidl_generator_type_description.generate_type_hash with
#: the dependencies' include paths at $VIRTUAL_ENV/share/<package>; the value is the first
#: entry of type_hashes in each type's .json. They reproduce the recorded values above. The
#: rosbag2_interfaces services were computed the same way (2026-12-17) from rosbag2's jazzy
#: branch (0.26.5; these files are unchanged since 0.17 and the same on master), a method
#: that also reproduces the wheels' own std_srvs/srv/Trigger, SetBool and Empty hashes.
UPSTREAM = {
    "simulation_interfaces/srv/GetSimulatorFeatures":
        "RIHS01_abb9439c8cf196722a469fb6c68b44b484f198c2a1356ac38849a29c2a20a794",
    "simulation_interfaces/srv/GetSimulationState":
        "RIHS01_3362dcebee4b1afebbf9c4beee5c79c1455385aded62092a892d61fde8644f30",
    "simulation_interfaces/srv/SetSimulationState":
        "RIHS01_a868b916dce49974f637ba252141258c4b07b0c06858b88af560e3eb6bfbcb30",
    "simulation_interfaces/srv/ResetSimulation":
        "RIHS01_4ce285d7ff9b8ac70dcc95161f32bf54c05a6f4b13427990e41ab40c36c39646",
    "simulation_interfaces/srv/StepSimulation":
        "RIHS01_913fe0653690ce6bf8f09f316e6a626747012e9fca31e26719910d417aa8565c",
    "simulation_interfaces/action/SimulateSteps":
        "RIHS01_f0837c898e1219cd73bf4c041feab41e8c533e8e1057e982744dba7b093467eb",
    "control_msgs/action/FollowJointTrajectory":
        "RIHS01_738ebcb7a2d7cfa42f9f1001cc99ce3a4383d1cfe508015d9be8485e4b1c66f6",
    "tf2_msgs/msg/TFMessage":
        "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    # computed as the comment says
    "simulation_interfaces/msg/Result":
        "RIHS01_cf43a306adff3337a0a47143d8f5689933bc70a30478f13b077dc1fe3bc5ad17",
    "simulation_interfaces/msg/SimulationState":
        "RIHS01_bb9f87ccdd98fba113052a512d9801e84ce732d0a2b3c2b0cb281828de36e415",
    "simulation_interfaces/msg/SimulatorFeatures":
        "RIHS01_8b101c8529bc0ea3dcf056078254768f39832b9ef0adaf93bd5cea96c0de3305",
    "control_msgs/msg/JointTolerance":
        "RIHS01_c254f9cece0f3b733017b6990fd46d1326e25242d6b8844398c97d9a88e7d648",
    "control_msgs/msg/JointComponentTolerance":
        "RIHS01_739ea7566931944d33830fa10f1bf5e7a7fbdc3172bce7a7eaac642bd6e3ffa4",
    "rosbag2_interfaces/srv/Burst":
        "RIHS01_3cba361b055bbec262593fcb727aeb9fb6d096f70b50e6cd9b548b63296f2380",
    "rosbag2_interfaces/srv/GetRate":
        "RIHS01_c4f24894657b45b0cca8c720ce039924cfa1a5b8baa7d1ffd94881812d8700eb",
    "rosbag2_interfaces/srv/IsPaused":
        "RIHS01_c4d007c4a9ca1a76729d96b81c20db85b88b454eee371c0d8afe3aa31b899a40",
    "rosbag2_interfaces/srv/Pause":
        "RIHS01_b101e6aaf344c37f1405f5a1f484fee1c7d2acc61c6f04aeb636e9ab3f51a497",
    "rosbag2_interfaces/srv/PlayNext":
        "RIHS01_2b397d59555ce383e6af4b4e43142934ad4b208bd7da01409d472f1fa481d45b",
    "rosbag2_interfaces/srv/Resume":
        "RIHS01_fb4a116a8bdfc09c4c9f48df3b295d1f546053b4bb145bcbd4c92e7eef9896b8",
    "rosbag2_interfaces/srv/Seek":
        "RIHS01_6e9b6b38c44f111e36e43903da565fb2775ab0f0e69c02169a5fb0f130b23eb4",
    "rosbag2_interfaces/srv/SetRate":
        "RIHS01_571e1d5335cc99a8e4132c46e4ea9bf873e85c39f23d375146cb7d249d939629",
    "rosbag2_interfaces/srv/TogglePaused":
        "RIHS01_c4382ba5856616caf3fb7b3ecffd0eb244015814861263ccc8241b2f6c9463ae",
}
#: The types of the DDS topics an action's feedback travels on (computed as above).
FEEDBACK = {
    "control_msgs/action/FollowJointTrajectory_FeedbackMessage":
        "RIHS01_80398fcb9674a79081a9906e2ccf0c804dd7cb15e22e362e606ee87186beab71",
}

HINT = (f"the standard interfaces are not built in {PREFIX}: run crawler-ros build-interfaces "
        "(make does it)")


@pytest.fixture
def built() -> None:
    """The packages are built and installed; else fail under make test, skip elsewhere."""
    stamp = b.read_stamp(PREFIX)
    if missing() or stamp is None or stamp.get("state") != "installed":
        if os.environ.get("CRAWLER_ROS_REQUIRE_INTERFACES"):
            pytest.fail(HINT, pytrace=False)
        pytest.skip(HINT)


@pytest.fixture
def build_tools() -> None:
    """cmake, the compilers and the ROS build wheels are installed, as for ``built``."""
    try:
        b.check_tools(b.build_env(PREFIX))
        b.check_wheels(PREFIX)
    except b.BuildError as e:
        if os.environ.get("CRAWLER_ROS_REQUIRE_INTERFACES"):
            pytest.fail(str(e), pytrace=False)
        pytest.skip(str(e))


# --- what was built ----------------------------------------------------------------------


def type_hashes(type_name: str) -> dict[str, str]:
    """Every hash the installed type description of ``type_name`` lists (its own first)."""
    package, kind, name = type_name.split("/")
    doc = json.loads((PREFIX / "share" / package / kind / f"{name}.json").read_text())
    return {h["type_name"]: h["hash_string"] for h in doc["type_hashes"]}


@pytest.mark.parametrize("type_name", sorted(UPSTREAM))
def test_built_type_hash_is_upstreams(built: None, type_name: str) -> None:
    hashes = type_hashes(type_name)
    assert next(iter(hashes)) == type_name
    assert hashes[type_name] == UPSTREAM[type_name]
    for other, value in hashes.items():  # the nested types of ours hash like upstream too
        assert UPSTREAM.get(other, FEEDBACK.get(other, value)) == value, other


def test_exactly_the_defined_types_are_built(built: None) -> None:
    """Every definition is built and nothing else: the installed interface lists (the ament
    index) are the definitions' files."""
    for package in PACKAGES:
        index = PREFIX / "share/ament_index/resource_index/rosidl_interfaces" / package
        listed = {line for line in index.read_text().split("\n") if line.endswith(
            (".msg", ".srv", ".action"))}
        defined = {str(p.relative_to(b.DEFINITIONS / package))
                   for p in (b.DEFINITIONS / package).glob("*/*.*")}
        assert listed == defined, package
        assert {f"{package}/{d.rsplit('.', 1)[0]}" for d in defined} <= set(UPSTREAM), package


FRESH = r"""
import rclpy
from rclpy.action import ActionServer
from rclpy.serialization import deserialize_message, serialize_message
from builtin_interfaces.msg import Duration, Time
from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointComponentTolerance, JointTolerance
from geometry_msgs.msg import TransformStamped
from rosbag2_interfaces.srv import (Burst, GetRate, IsPaused, Pause, PlayNext, Resume, Seek,
                                    SetRate, TogglePaused)
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import SimulationState, SimulatorFeatures
from simulation_interfaces.srv import (GetSimulationState, GetSimulatorFeatures,
                                       ResetSimulation, SetSimulationState, StepSimulation)
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectoryPoint

goal = FollowJointTrajectory.Goal()
goal.trajectory.joint_names = ["segment_1", "segment_2"]
goal.trajectory.points = [JointTrajectoryPoint(positions=[0.25, -1.5],
                                               time_from_start=Duration(sec=2))]
goal.goal_tolerance = [JointTolerance(name="segment_2", position=1e-3)]
goal.component_path_tolerance = [JointComponentTolerance(
    joint_name="base", component=JointComponentTolerance.ROTATION, velocity=0.5)]
goal.goal_time_tolerance = Duration(nanosec=250_000_000)
tf = TFMessage(transforms=[TransformStamped(child_frame_id="leg_1")])
feat = SimulatorFeatures(features=[SimulatorFeatures.STEP_SIMULATION_ACTION],
                         spawn_formats=["urdf"], custom_info="x")
for msg in (goal, tf, feat, SimulationState(state=SimulationState.STATE_PAUSED),
            StepSimulation.Request(steps=7), SimulateSteps.Feedback(remaining_steps=3),
            Seek.Request(time=Time(sec=12, nanosec=5)), SetRate.Request(rate=0.25),
            Burst.Request(num_messages=2**64 - 1), GetRate.Response(rate=2.0),
            IsPaused.Response(paused=True), PlayNext.Response(success=True)):
    assert deserialize_message(serialize_message(msg), type(msg)) == msg, msg
assert StepSimulation.Request().steps == 1
assert SetSimulationState.Response.INCORRECT_TRANSITION == 103
assert ResetSimulation.Request.SCOPE_ALL == 255
assert FollowJointTrajectory.Result.GOAL_TOLERANCE_VIOLATED == -5
rclpy.init()
node = rclpy.create_node("fresh")
node.create_publisher(TFMessage, "/tf", 10)
for srv in (GetSimulatorFeatures, GetSimulationState, SetSimulationState, ResetSimulation,
            StepSimulation, Pause, Resume, TogglePaused, IsPaused, PlayNext, Burst, Seek,
            SetRate, GetRate):
    node.create_service(srv, srv.__name__, lambda req, res: res)
ActionServer(node, FollowJointTrajectory, "fjt", lambda gh: FollowJointTrajectory.Result())
ActionServer(node, SimulateSteps, "steps", lambda gh: SimulateSteps.Result())
print("ok")
"""


def test_fresh_interpreter_imports_them_with_the_documented_environment(
        built: None, domain: int, tmp_path: Path) -> None:
    """Nothing but AMENT_PREFIX_PATH=$VIRTUAL_ENV (and DDS on loopback): the packages import,
    their messages serialise, and rclpy creates endpoints of every type."""
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "AMENT_PREFIX_PATH": str(PREFIX),
           "ROS_LOG_DIR": str(tmp_path), "ROS_DOMAIN_ID": str(domain),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    out = subprocess.run([sys.executable, "-c", FRESH], env=env, capture_output=True,
                         text=True, timeout=60, cwd=tmp_path)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stdout + out.stderr


# --- between two processes ---------------------------------------------------------------

SERVER = r"""
import time
import rclpy
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from control_msgs.action import FollowJointTrajectory
from geometry_msgs.msg import TransformStamped
from simulation_interfaces.msg import Result, SimulatorFeatures
from simulation_interfaces.srv import GetSimulatorFeatures, StepSimulation
from tf2_msgs.msg import TFMessage

rclpy.init()
node = rclpy.create_node("iface_server", namespace="/iface_test")


def step(req, res):
    res.result.result = Result.RESULT_OK
    res.result.error_message = f"stepped {req.steps}"
    return res


def features(req, res):
    res.features.features = [SimulatorFeatures.STEP_SIMULATION_SINGLE,
                             SimulatorFeatures.STEP_SIMULATION_ACTION]
    res.features.custom_info = "test server"
    return res


def follow(goal_handle):
    goal = goal_handle.request
    feedback = FollowJointTrajectory.Feedback()
    feedback.joint_names = list(goal.trajectory.joint_names)
    feedback.desired = goal.trajectory.points[-1]
    feedback.error.positions = [t.position for t in goal.goal_tolerance]
    result = FollowJointTrajectory.Result()
    result.error_code = FollowJointTrajectory.Result.GOAL_TOLERANCE_VIOLATED
    result.error_string = (f"{goal.goal_tolerance[0].name} "
                           f"{goal.component_path_tolerance[0].component} "
                           f"{goal.goal_time_tolerance.nanosec}")
    for _ in range(500):  # feedback until the client has seen it and cancels (<= 10 s)
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
            return result
        goal_handle.publish_feedback(feedback)
        time.sleep(0.02)
    goal_handle.abort()
    return result


group = ReentrantCallbackGroup()
node.create_service(StepSimulation, "step_simulation", step)
node.create_service(GetSimulatorFeatures, "get_simulator_features", features)
ActionServer(node, FollowJointTrajectory, "follow_joint_trajectory", follow,
             cancel_callback=lambda gh: CancelResponse.ACCEPT, callback_group=group)
tf = node.create_publisher(TFMessage, "/tf", 10)
msg = TFMessage(transforms=[TransformStamped(child_frame_id=f"leg_{i}") for i in (1, 2, 3)])
msg.transforms[2].transform.translation.x = 2.5
node.create_timer(0.05, lambda: tf.publish(msg))
executor = MultiThreadedExecutor(num_threads=3)
executor.add_node(node)
print("ready", flush=True)
try:
    executor.spin()
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def ros(module: str) -> Any:
    """A ROS module (untyped)."""
    return importlib.import_module(module)


class Server:
    """The server script in a process of its own on the test's domain."""

    def __init__(self, domain: int, tmp_path: Path) -> None:
        from ros_helpers import ros_env

        self.log = tmp_path / "server.out"
        with open(self.log, "w") as out:
            self.proc = subprocess.Popen([sys.executable, "-c", SERVER], stdout=out,
                                         stderr=subprocess.STDOUT, env=ros_env(domain, tmp_path),
                                         start_new_session=True)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)


def test_service_action_and_topic_round_trip_between_processes(
        built: None, domain: int, client: Any, tmp_path: Path) -> None:
    from ros_helpers import wait_until

    # the ROS packages have no type information: their modules are Any here
    si_msg, si_srv = ros("simulation_interfaces.msg"), ros("simulation_interfaces.srv")
    cm_msg, cm_action = ros("control_msgs.msg"), ros("control_msgs.action")
    fjt = cm_action.FollowJointTrajectory
    point = ros("trajectory_msgs.msg").JointTrajectoryPoint
    duration = ros("builtin_interfaces.msg").Duration
    tf_message = ros("tf2_msgs.msg").TFMessage

    server = Server(domain, tmp_path)
    try:
        tfs = client.subscribe(tf_message, "/tf")
        res = client.call(si_srv.StepSimulation, "/iface_test/step_simulation",
                          si_srv.StepSimulation.Request(steps=12), timeout=20)
        assert res.result.result == si_msg.Result.RESULT_OK
        assert res.result.error_message == "stepped 12"
        res = client.call(si_srv.GetSimulatorFeatures, "/iface_test/get_simulator_features",
                          si_srv.GetSimulatorFeatures.Request(), timeout=20)
        assert list(res.features.features) == [si_msg.SimulatorFeatures.STEP_SIMULATION_SINGLE,
                                                si_msg.SimulatorFeatures.STEP_SIMULATION_ACTION]
        assert res.features.custom_info == "test server"

        action = ros("rclpy.action").ActionClient(client.node, fjt,
                                                  "/iface_test/follow_joint_trajectory")
        assert action.wait_for_server(timeout_sec=20), server.log.read_text()
        goal = fjt.Goal()
        goal.trajectory.joint_names = ["segment_1", "segment_2"]
        goal.trajectory.points = [point(positions=[0.1, 0.2]),
                                  point(positions=[0.3, -0.4], time_from_start=duration(sec=1))]
        goal.goal_tolerance = [cm_msg.JointTolerance(name="segment_2", position=0.01)]
        goal.component_path_tolerance = [cm_msg.JointComponentTolerance(
            joint_name="segment_1", component=cm_msg.JointComponentTolerance.TRANSLATION)]
        goal.goal_time_tolerance = duration(nanosec=500_000_000)
        feedbacks: list[Any] = []
        sent = action.send_goal_async(goal, feedback_callback=feedbacks.append)
        assert wait_until(sent.done, 20)
        handle = sent.result()
        assert handle.accepted
        assert wait_until(lambda: bool(feedbacks), 20)
        feedback = feedbacks[0].feedback
        assert list(feedback.joint_names) == ["segment_1", "segment_2"]
        assert list(feedback.desired.positions) == [0.3, -0.4]
        assert feedback.desired.time_from_start.sec == 1
        assert list(feedback.error.positions) == [0.01]
        canceled = handle.cancel_goal_async()
        assert wait_until(canceled.done, 20)
        got = handle.get_result_async()
        assert wait_until(got.done, 20)
        assert got.result().status == ros("action_msgs.msg").GoalStatus.STATUS_CANCELED
        result = got.result().result
        assert result.error_code == fjt.Result.GOAL_TOLERANCE_VIOLATED
        assert result.error_string == (
            f"segment_2 {cm_msg.JointComponentTolerance.TRANSLATION} 500000000")

        assert wait_until(lambda: bool(tfs), 20)
        assert [t.child_frame_id for t in tfs[0].transforms] == ["leg_1", "leg_2", "leg_3"]
        assert tfs[0].transforms[2].transform.translation.x == 2.5
        # what DDS announces: the upstream hashes
        topics = {"/tf": UPSTREAM["tf2_msgs/msg/TFMessage"],
                  "/iface_test/follow_joint_trajectory/_action/feedback":
                      FEEDBACK["control_msgs/action/FollowJointTrajectory_FeedbackMessage"]}
        for topic, want in topics.items():
            infos = client.node.get_publishers_info_by_topic(topic)
            assert infos and {str(i.topic_type_hash) for i in infos} == {want}, topic
        action.destroy()
    finally:
        server.stop()


# --- the command -------------------------------------------------------------------------


def test_second_run_is_a_no_op(built: None) -> None:
    """A second build-interfaces finds its stamp up to date: it builds nothing and leaves the
    stamp (with the first build's time and timings) as it was."""
    stamp = PREFIX / b.STAMP_NAME
    before, mtime = stamp.read_bytes(), stamp.stat().st_mtime_ns
    out = subprocess.run([str(CRAWLER_ROS), "build-interfaces"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "up to date" in out.stderr and "configure" not in out.stderr, out.stderr
    assert stamp.read_bytes() == before and stamp.stat().st_mtime_ns == mtime
    assert b.up_to_date(b.read_stamp(PREFIX), json.loads(before)["digest"], PREFIX)


def test_missing_cmake_is_one_line_with_the_apt_hint(tmp_path: Path) -> None:
    """With the compilers and make on PATH but no cmake: one line naming the apt-get line,
    exit 2, nothing touched."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in ("cc", "c++", "make"):
        where = shutil.which(tool)
        if where is None:
            pytest.skip(f"{tool} is not installed here")
        (bin_dir / tool).symlink_to(where)
    stamp = PREFIX / b.STAMP_NAME
    before = stamp.read_bytes() if stamp.exists() else None
    env = {k: v for k, v in os.environ.items() if k not in ("CC", "CXX")}
    env["PATH"] = str(bin_dir)
    out = subprocess.run([str(CRAWLER_ROS), "build-interfaces"], capture_output=True,
                         text=True, timeout=60, env=env)
    assert out.returncode == 2
    assert out.stdout == ""
    lines = out.stderr.splitlines()
    assert len(lines) == 1, out.stderr
    sudo = "" if os.geteuid() == 0 else "sudo "
    assert lines[0] == f"crawler-ros build-interfaces needs cmake: {sudo}apt-get install -y cmake"
    assert (stamp.read_bytes() if stamp.exists() else None) == before


def test_every_missing_tool_is_named_once() -> None:
    """No C++ compiler and no make either: one error with all of them."""
    with pytest.raises(b.BuildError) as e:
        b.check_tools({"PATH": "/nonexistent", "CC": "no-such-cc", "CXX": "no-such-c++"})
    sudo = "" if os.geteuid() == 0 else "sudo "
    assert str(e.value) == ("needs cmake, make, no-such-cc and no-such-c++: "
                            f"{sudo}apt-get install -y cmake make gcc g++")


def test_no_virtual_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "prefix", sys.base_prefix)
    with pytest.raises(b.BuildError, match="^no virtual environment is active: "):
        b.build_interfaces()


def test_a_failing_build_names_its_log_and_the_reason(build_tools: None, tmp_path: Path) -> None:
    """A definition the generators reject: configure fails, and the one line says why and
    where the log is; nothing is installed."""
    source = tmp_path / "tf2_msgs"
    shutil.copytree(b.DEFINITIONS / "tf2_msgs", source)
    (source / "msg" / "TFMessage.msg").write_text(
        "geometry_msgs/TransformStamped[] transforms\nfloat64 x not_a_number\n")
    env = b.build_env(PREFIX)
    tools = b.check_tools(env)
    with pytest.raises(b.BuildError) as e:
        b.build_package("tf2_msgs", source, tmp_path / "build", tmp_path / "stage", PREFIX,
                        env, tools["cmake"], 1)
    message = str(e.value)
    log = tmp_path / "build" / "tf2_msgs.log"
    assert message.startswith("tf2_msgs: configure failed: rosidl_adapter.parser.InvalidValue: "
                              "value 'not_a_number' can not be converted to type 'float64'")
    assert message.endswith(f"(log: {log})") and "\n" not in message
    assert "not_a_number" in log.read_text()
    assert not (tmp_path / "stage").exists()
    assert sorted(p.name for p in source.rglob("*")) == ["CMakeLists.txt", "TFMessage.msg",
                                                         "msg", "package.xml"]  # built outside


# --- the pieces, without a build ---------------------------------------------------------


@pytest.mark.parametrize(("log", "line"), [
    ("-- Found ament_cmake\nCMake Error at CMakeLists.txt:14 (rosidl_generate_interfaces):\n"
     "  Unknown CMake command \"rosidl_generate_interfaces\".\n\n\n-- Configuring incomplete, "
     "errors occurred!\nSee also \"/tmp/x/CMakeOutput.log\".\n",
     "CMake Error at CMakeLists.txt:14 (rosidl_generate_interfaces): Unknown CMake command "
     "\"rosidl_generate_interfaces\"."),
    ("[ 10%] Generating C code\nTraceback (most recent call last):\n  File \"x.py\", line 3\n"
     "    raise KeyError(name)\nKeyError: 'foo_msgs'\ngmake[2]: *** [build.make:75: x.json] "
     "Error 1\ngmake[1]: *** [Makefile2:204: all] Error 2\ngmake: *** [all] Error 2\n",
     "KeyError: 'foo_msgs'"),
    ("[ 50%] Building C object x.c.o\n/tmp/b/x.c:12:5: error: unknown type name 'foo'\n"
     "   12 |     foo y;\n      |     ^~~\ngmake[2]: *** [x.c.o] Error 1\n",
     "/tmp/b/x.c:12:5: error: unknown type name 'foo'"),
    ("-- Installing: /p/share/x\nKilled\ngmake: *** [all] Error 137\n", "Killed"),
    ("", "no output"),
])
def test_last_meaningful_line(tmp_path: Path, log: str, line: str) -> None:
    path = tmp_path / "x.log"
    path.write_text(log)
    assert b.last_meaningful_line(path) == line


def stage(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)


def test_staged_package_moves_into_place_replacing_only_its_own(tmp_path: Path) -> None:
    """Directories named after the package go whole, other files one by one, the Python
    package and the ament markers last; the old install of ours is replaced, files of
    others in shared directories stay, and a path of another owner is reported."""
    prefix, staging = tmp_path / "venv", tmp_path / "staging"
    site = "lib/python3.11/site-packages"
    stage(prefix, {f"{site}/foo_msgs/old.py": "old", "lib/libfoo_msgs__old.so": "old",
                   "lib/libother.so": "theirs", f"{site}/other/__init__.py": "theirs",
                   "share/ament_index/resource_index/packages/other": ""})
    old = {"foo_msgs": [f"{site}/foo_msgs", "lib/libfoo_msgs__old.so"]}
    staged = Path(f"{staging / 'foo_msgs'}{prefix}")
    stage(staged, {f"{site}/foo_msgs/__init__.py": "new", f"{site}/foo_msgs/msg/_x.py": "new",
                   f"{site}/foo_msgs-1.0-py3.11.egg-info/PKG-INFO": "new",
                   "lib/libfoo_msgs__rosidl_generator_c.so": "new",
                   "share/foo_msgs/package.xml": "new", "include/foo_msgs/foo_msgs/x.h": "new",
                   "share/ament_index/resource_index/packages/foo_msgs": ""})
    entries = b.staged_entries("foo_msgs", staged)
    assert entries == ["include/foo_msgs", "lib/libfoo_msgs__rosidl_generator_c.so",
                       "share/foo_msgs", f"{site}/foo_msgs",
                       f"{site}/foo_msgs-1.0-py3.11.egg-info",
                       "share/ament_index/resource_index/packages/foo_msgs"]
    new = {"foo_msgs": entries}
    assert b.foreign_entries(prefix, new, old) == []
    assert b.foreign_entries(prefix, new, {}) == [f"{site}/foo_msgs"]
    trash = staging / ".trash"
    trash.mkdir()
    b.move_into_place(prefix, staging, new, old, trash)
    assert (prefix / site / "foo_msgs/__init__.py").read_text() == "new"
    assert not (prefix / site / "foo_msgs/old.py").exists()
    assert not (prefix / "lib/libfoo_msgs__old.so").exists()
    assert (prefix / "lib/libother.so").read_text() == "theirs"
    assert (prefix / site / "other/__init__.py").read_text() == "theirs"
    assert (prefix / "share/ament_index/resource_index/packages/other").exists()
    assert (prefix / "include/foo_msgs/foo_msgs/x.h").read_text() == "new"
    assert b.installed_size(prefix, new) == 6 * len("new")


def test_a_stamp_is_input_too(tmp_path: Path) -> None:
    """A stamp whose entries leave the prefix, or that is not ours, is no stamp."""
    good = {"format": b.STAMP_FORMAT, "state": "installed", "digest": "d",
            "entries": {p: [f"share/{p}"] for p in PACKAGES}}
    b.write_stamp(tmp_path, good)
    assert b.read_stamp(tmp_path) == good
    assert not b.up_to_date(good, "d", tmp_path)  # listed, but not there
    for p in PACKAGES:
        (tmp_path / "share" / p).mkdir(parents=True)
    assert b.up_to_date(good, "d", tmp_path) and not b.up_to_date(good, "e", tmp_path)
    for entries in (["../../etc/passwd"], ["/etc/passwd"], ["share//x"], [3], "share/x"):
        b.write_stamp(tmp_path, {**good, "entries": {"tf2_msgs": entries}})
        assert b.read_stamp(tmp_path) is None, entries
    (tmp_path / b.STAMP_NAME).write_text("{not json")
    assert b.read_stamp(tmp_path) is None
    (tmp_path / b.STAMP_NAME).unlink()
    (tmp_path / b.STAMP_NAME).symlink_to(tmp_path / "elsewhere.json")
    assert b.read_stamp(tmp_path) is None


def test_the_digest_follows_definitions_tools_and_wheels() -> None:
    tools = {"cmake": "cmake version 3.25.1"}
    wheels = ["ros-rosidl-generator-py==0.22.2"]
    first = b.digest(tools, wheels)
    assert first == b.digest(dict(tools), list(wheels))
    assert first != b.digest({"cmake": "cmake version 3.28.0"}, wheels)
    assert first != b.digest(tools, ["ros-rosidl-generator-py==0.22.3"])
    assert any(w.startswith("ros-rosidl-generator-py==") for w in b.wheel_versions())


def test_definitions_are_ignored_by_colcon_and_rosdep() -> None:
    """A colcon workspace with crawler_ros in it must not build these packages over the
    distribution's (colcon and catkin_pkg skip a folder with COLCON_IGNORE)."""
    assert (b.DEFINITIONS / "COLCON_IGNORE").is_file()
    catkin_pkg = pytest.importorskip("catkin_pkg.packages")
    assert catkin_pkg.find_package_paths(str(b.DEFINITIONS.parent)) == []
    assert sorted(p.name for p in b.DEFINITIONS.iterdir() if p.is_dir()) == sorted(PACKAGES)


def test_one_build_at_a_time(build_tools: None, tmp_path: Path) -> None:
    """A second build-interfaces on the same venv waits for the first; past its bound it
    stops, untouched. (The lock is held only for a moment: a concurrent no-op run of another
    test waits it out.)"""
    stamp = PREFIX / b.STAMP_NAME
    before = stamp.read_bytes() if stamp.exists() else None
    said: list[str] = []
    with b.locked(PREFIX), pytest.raises(b.BuildError, match="^another build-interfaces is "
                                                             r"running on .* \(waited 0 s\)$"):
        b.build_interfaces(force=True, say=said.append, lock_timeout=0.3)
    assert said == [f"waiting for another build-interfaces on {PREFIX} ..."]
    assert (stamp.read_bytes() if stamp.exists() else None) == before
