"""Layering and packaging: the model imports no ROS; package metadata is complete."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from crawler_ros.requirements import ROS_PACKAGES

ROOT = Path(__file__).resolve().parents[1]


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
