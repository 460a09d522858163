"""The robot model and config/ros2_control without ROS: the URDF read by ROS's own parser
(urdf_parser_py), the shipped xacro expanded by xacro, the controller YAML and the launch
file against the simulator's tables and topic contract (topic_based_ros2_control: commands
on a reliable depth-1 writer, states read best effort)."""

from __future__ import annotations

import io
import sys
import xml.etree.ElementTree as ET
from contextlib import redirect_stderr
from pathlib import Path

import pytest
import yaml

from crawler_ros import dialect, robot
from crawler_ros.model import CrawlerParams
from crawler_ros.tables import SIM

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "ros2_control"


def parse(text: str):  # urdf_parser_py warns on stderr about tags it does not know
    from urdf_parser_py.urdf import URDF

    with redirect_stderr(io.StringIO()):
        return URDF.from_xml_string(text)


@pytest.mark.parametrize("n", [1, 2, 5])
def test_urdf_parses_with_one_link_per_leg(n: int) -> None:
    lengths = [0.5 + 0.25 * i for i in range(n)]
    params = CrawlerParams([1.0] * n, lengths, 1.0, 1.5)
    model = parse(robot.urdf(params, "map", "r2/", max_eps_rate=3.0))
    assert model.get_root() == "map"
    assert [link.name for link in model.links] == ["map", *dialect.leg_frames(n, "r2/")]
    joints = {j.name: j for j in model.joints}
    assert set(joints) == {"r2/leg_1_pose", *dialect.segment_names(n)}
    for i, name in enumerate(dialect.segment_names(n)):
        j = joints[name]
        assert (j.type, j.parent, j.child) == ("prismatic", f"r2/leg_{i + 1}", f"r2/leg_{i + 2}")
        assert list(j.origin.xyz) == [lengths[i], 0.0, 0.0] and list(j.axis) == [1.0, 0.0, 0.0]
        assert j.limit.velocity == 3.0 and j.limit.lower == -1.0
    for k, link in enumerate(model.links[1:]):  # a sphere and the halves of its segments
        kinds = sorted(type(v.geometry).__name__ for v in link.visuals)
        assert kinds == sorted(["Sphere"] + ["Cylinder"] * ((k < n) + (k > 0)))


def test_tf_values_are_the_legs() -> None:
    assert robot.leg_transforms([-0.5, 0.25, 1.0], "a/") == [
        ("a/leg_1", -0.5), ("a/leg_2", 0.25), ("a/leg_3", 1.0)]
    assert dialect.frame_prefix("/") == "" and dialect.frame_prefix("/robot1") == "robot1/"


def test_ros2_control_block_names_the_joints_and_topics() -> None:
    text = robot.urdf(CrawlerParams([1.0] * 3, [1.0] * 3, 1.0, 1.5), "world",
                      ros2_control=("/c/joint_commands", "/c/joint_states"))
    block = ET.fromstring(text).find("ros2_control")
    assert block is not None and block.get("type") == "system"
    hw = block.find("hardware")
    assert hw.findtext("plugin") == "topic_based_ros2_control/TopicBasedSystem"
    params = {p.get("name"): p.text for p in hw.findall("param")}
    assert params == {"joint_commands_topic": "/c/joint_commands",
                      "joint_states_topic": "/c/joint_states"}
    joints = block.findall("joint")
    assert [j.get("name") for j in joints] == dialect.segment_names(3)
    urdf_joints = {j.name for j in parse(text).joints}
    for j in joints:
        assert j.get("name") in urdf_joints  # ros2_control joints exist in the URDF
        assert [c.get("name") for c in j.findall("command_interface")] == ["position"]
        assert [s.get("name") for s in j.findall("state_interface")] == ["position", "velocity"]


def test_the_shipped_xacro_is_generated_and_expands() -> None:
    import xacro

    path = CONFIG / "crawler.ros2_control.xacro"
    assert path.read_text() == robot.xacro_macro(), "regenerate: python -m crawler_ros.robot " \
                                                    "--xacro > config/ros2_control/" \
                                                    "crawler.ros2_control.xacro"
    text = ('<robot name="x" xmlns:xacro="http://www.ros.org/wiki/xacro">'
            f'<xacro:include filename="{path}"/><link name="world"/>'
            '<xacro:crawler_ros2_control segments="4" commands="/k/joint_commands" '
            'states="/k/joint_states"/></robot>')
    parsed = xacro.parse(text)
    xacro.process_doc(parsed)  # expands in place, as `xacro FILE` does
    got = ET.fromstring(parsed.toxml()).find("ros2_control")
    want = ET.fromstring(robot.ros2_control_block(4, "/k/joint_commands", "/k/joint_states"))
    assert got is not None and _same(got, want)


def _same(a: ET.Element, b: ET.Element) -> bool:
    return (a.tag, a.attrib, (a.text or "").strip()) == (b.tag, b.attrib, (b.text or "").strip()) \
        and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))


def test_controllers_yaml_matches_the_block() -> None:
    data = yaml.safe_load((CONFIG / "controllers.yaml").read_text())
    cm = data["controller_manager"]["ros__parameters"]
    assert cm["joint_state_broadcaster"]["type"] == \
        "joint_state_broadcaster/JointStateBroadcaster"
    assert cm["joint_trajectory_controller"]["type"] == \
        "joint_trajectory_controller/JointTrajectoryController"
    jtc = data["joint_trajectory_controller"]["ros__parameters"]
    (section,) = yaml.safe_load((ROOT / "config" / "crawler.yaml").read_text()).values()
    n = len(section["ros__parameters"]["stiffness"])  # the default crawler's N
    assert jtc["joints"] == dialect.segment_names(n)
    block = ET.fromstring(robot.ros2_control_block(n, "c", "s"))
    commands = {c.get("name") for c in block.iter("command_interface")}
    states = {s.get("name") for s in block.iter("state_interface")}
    assert set(jtc["command_interfaces"]) <= commands and set(jtc["state_interfaces"]) <= states


def test_the_ros2_control_launch_file() -> None:
    root = ET.parse(CONFIG / "ros2_control.launch.xml").getroot()
    args = {a.get("name"): a.get("default") for a in root.findall("arg")}
    assert all(a.get("description") for a in root.findall("arg"))
    nodes = root.findall("node")
    assert [(n.get("pkg"), n.get("exec")) for n in nodes] == [
        ("crawler_ros", "crawler_sim"), ("controller_manager", "ros2_control_node"),
        ("controller_manager", "spawner"), ("controller_manager", "spawner")]
    sim = nodes[0]
    params = {p.get("name"): p.get("value") for p in sim.findall("param") if p.get("name")}
    assert params == {"ros2_control": "true"}
    SIM["ros2_control"].check(yaml.safe_load(params["ros2_control"]))
    (remap,) = nodes[1].findall("remap")
    assert remap.get("from") == "~/robot_description"
    assert remap.get("to") == f"/$(var namespace)/{dialect.ROBOT_DESCRIPTION}"
    assert args["namespace"] == "crawler"
    for value in args.values():
        assert value is not None
        rel = value.replace("$(find-pkg-share crawler_ros)/", "")
        if rel.endswith((".yaml", ".xml")):
            assert (ROOT / rel).is_file(), rel
    assert [n.get("args") for n in nodes[2:]] == ["joint_state_broadcaster",
                                                  "joint_trajectory_controller"]


def test_qos_meets_topic_based_ros2_control() -> None:
    pytest.importorskip("rclpy")
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

    from crawler_ros.nodes import qos

    # its command writer: reliable, depth 1 -> our reader must not ask for more than reliable
    writer = QoSProfile(depth=1)
    assert writer.reliability == ReliabilityPolicy.RELIABLE
    assert qos.COMMANDS.reliability == ReliabilityPolicy.RELIABLE
    assert qos.COMMANDS.durability == writer.durability
    # its state reader: SensorDataQoS (best effort) matches our reliable writer
    assert qos_profile_sensor_data.reliability == ReliabilityPolicy.BEST_EFFORT
    assert qos.STATE.durability == qos_profile_sensor_data.durability
    names = {i.name: i for i in SIM.interfaces}
    assert names[dialect.JOINT_COMMANDS].type_name == "sensor_msgs/msg/JointState"
    assert names[dialect.JOINT_STATES].type_name == "sensor_msgs/msg/JointState"
    assert sys.modules["crawler_ros.nodes.qos"] is qos
