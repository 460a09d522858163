"""Layering and packaging: the floors of docs/architecture.md hold on the import graph, the
floors below the nodes import no ROS; package metadata is complete."""

from __future__ import annotations

import ast
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from crawler_ros.requirements import ROS_PACKAGES

ROOT = Path(__file__).resolve().parents[1]


#: docs/architecture.md's floors: a module may import from its floor and the ones below.
FLOORS = {
    0: ("timebase", "documents", "outputs", "processes", "ros_env", "stopping",
        "requirements", "oneline"),
    1: ("model",),
    2: ("tables", "parameters", "dialect"),
    3: ("sim", "control", "bag", "live", "view", "sweep", "analysis", "apidoc", "interfaces",
        "robot"),
    4: ("nodes",),
    5: ("cli",),
}
ROS = ("rclpy", "rosidl_runtime_py", "rcl_interfaces", "builtin_interfaces", "std_msgs",
       "std_srvs", "sensor_msgs", "geometry_msgs", "trajectory_msgs", "visualization_msgs",
       "rosgraph_msgs", "diagnostic_msgs", "simulation_interfaces", "control_msgs", "tf2_msgs",
       "rosbag2_interfaces", "action_msgs", "service_msgs")


def floor_of(module: str) -> int:
    """The floor of ``crawler_ros.<room>...`` (the package's own __init__ is floor 0)."""
    parts = module.split(".")
    room = parts[1] if len(parts) > 1 else "timebase"
    if room.startswith("__"):  # crawler_ros.__version__ and the like: the package itself
        return 0
    floor = next((f for f, rooms in FLOORS.items() if room in rooms), None)
    assert floor is not None, f"crawler_ros.{room} has no floor: add it to FLOORS here and to " \
                              "docs/architecture.md"
    return floor


def imports(path: Path) -> list[tuple[str, int]]:
    """(imported module, line) of every import in a source file, relative ones resolved."""
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    package = parts[:-1] if parts[-1] != "__init__" else parts[:-1]
    if parts[-1] == "__init__":
        parts = parts[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
                if not node.module:  # from . import x: each x is a module
                    out += [(f"{name}.{a.name}", node.lineno) for a in node.names]
                    continue
            else:
                name = node.module or ""
            out.append((name, node.lineno))
    return out


def test_every_import_goes_down_the_floors() -> None:
    wrong = []
    for path in sorted((ROOT / "crawler_ros").rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        module = ".".join(rel.parts[:-1] if rel.parts[-1] == "__init__" else rel.parts)
        floor = floor_of(module)
        for name, line in imports(path):
            top = name.split(".")[0]
            if top == "crawler_ros" and name != "crawler_ros" and \
                    floor_of(name) > floor:
                wrong.append(f"{rel}:{line}: floor {floor} imports {name} "
                             f"(floor {floor_of(name)})")
            if top in ROS and floor < 4:
                wrong.append(f"{rel}:{line}: floor {floor} imports ROS ({name})")
    assert not wrong, "\n".join(wrong)


def test_plain_python_layers_import_no_ros() -> None:
    """The model, the bag format, the controllers, the analysis and the CLI need no ROS."""
    code = ("import sys, crawler_ros.model, crawler_ros.bag, crawler_ros.control, "
            "crawler_ros.analysis, crawler_ros.ros_env, crawler_ros.sim, crawler_ros.dialect, "
            "crawler_ros.parameters, crawler_ros.tables, crawler_ros.nodes.launcher, "
            "crawler_ros.cli.main; "
            "crawler_ros.cli.main.build_parser(); "  # every sub-command registered
            "bad = [m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosidl_runtime_py', 'std_msgs', 'sensor_msgs', 'matplotlib', 'dask', "
            "'distributed', 'foxglove')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr


def test_package_xml() -> None:
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "crawler_ros"
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root if e.tag.endswith("depend")}
    # rosdep's view holds every ROS package the nodes import (crawler_ros.requirements)
    for dep in (*ROS_PACKAGES, "python3-numpy", "python3-yaml", "python3-pytest"):
        assert dep in deps
    assert (ROOT / "resource" / "crawler_ros").exists()
    setup = (ROOT / "setup.py").read_text()
    assert "tests_require" not in setup and "extras_require" in setup


def test_ros_is_installed() -> None:
    """The node tests skip where rclpy is missing; this one says so instead of passing."""
    import importlib.util

    missing = [m for m in ("rclpy", "sensor_msgs", "rosgraph_msgs", "diagnostic_msgs")
               if importlib.util.find_spec(m) is None]
    assert not missing, f"ROS 2 packages missing ({missing}): pip install '.[ros]'"
