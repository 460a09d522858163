"""What crawler_ros needs besides itself: the one list.

``setup.py`` reads it (by path, before the package is installed) for ``install_requires`` and
the extras, the command line checks the modules of an extra before a command starts, and a
test holds ``package.xml`` (rosdep's view) to the same ROS packages. Plain data, no imports.
"""

from __future__ import annotations

#: Runtime dependencies: module -> pip requirement (lz4 and zstandard come with mcap, but the
#: bag reader imports them itself).
RUNTIME: dict[str, str] = {
    "numpy": "numpy", "yaml": "pyyaml", "mcap": "mcap>=1.1",
    "mcap_ros2": "mcap-ros2-support>=0.5", "lz4": "lz4", "zstandard": "zstandard",
}

#: ROS 2 packages the nodes import (module name = package name). From PyPI as ros-jazzy-*
#: wheels (cp310-cp313 x86_64; unpinned ros-* names resolve to newer distros), in a ROS install
#: from apt (package.xml).
ROS_PACKAGES: tuple[str, ...] = (
    "rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "std_srvs", "sensor_msgs",
    "geometry_msgs", "trajectory_msgs", "visualization_msgs", "rosgraph_msgs",
    "diagnostic_msgs",
)


def project(requirement: str) -> str:
    """The project name of a pip requirement (``mcap>=1.1`` -> ``mcap``)."""
    for mark in "<>=![; ":
        requirement = requirement.split(mark)[0]
    return requirement


def ros_wheel(package: str) -> str:
    """The PyPI wheel of a ROS 2 Jazzy package (rclpy with its Fast DDS middleware)."""
    return "ros-jazzy-" + package.replace("_", "-") + ("[fastrtps]" if package == "rclpy" else "")


#: Optional extras: name -> (what it brings, in words; pip requirements; modules it provides).
EXTRAS: dict[str, tuple[str, tuple[str, ...], tuple[str, ...]]] = {
    "ros": ("the ROS 2 wheels", tuple(ros_wheel(p) for p in ROS_PACKAGES), ROS_PACKAGES),
    "plot": ("matplotlib", ("matplotlib",), ("matplotlib",)),
    "sweep": ("dask, distributed and pyarrow",
              ("dask>=2026.8", "distributed>=2026.8", "pyarrow>=26"),
              ("dask", "distributed", "pyarrow")),
    # pre-1.0: measured with 0.30.3; websockets (the asyncio API of >= 14; measured with
    # 17.4) is the bridge's front that takes clients of every generation (live/gate.py)
    "live": ("the Foxglove SDK and websockets", ("foxglove-sdk>=0.30.3,<0.31", "websockets>=14"),
             ("foxglove", "websockets")),
    # crawler-ros build-interfaces: ament_cmake and the rosidl generators of the ROS wheels,
    # with the build dependencies those wheels use but do not declare (measured one by one in
    # a clean venv: without any of these, configuring an interface package fails)
    "interfaces": ("the ROS 2 build tools", tuple(ros_wheel(p) for p in (
        "ament_cmake", "ament_cmake_ros", "ament_cmake_include_directories",
        "ament_cmake_gmock", "ament_cmake_gtest", "ament_cmake_pytest", "ament_package",
        "python_cmake_module", "fastrtps_cmake_module", "rosidl_cmake", "rosidl_adapter",
        "rosidl_generator_type_description", "rosidl_generator_c",
        "rosidl_typesupport_fastrtps_c", "rosidl_typesupport_introspection_c",
        "rosidl_typesupport_c", "rosidl_generator_py")) + ("catkin_pkg",),
        ("ament_package", "rosidl_adapter", "catkin_pkg")),
    # pre-1.0: measured with 0.41.0 (crawler_ros.view.server reads its log, serves its page)
    "view": ("rerun-sdk", ("rerun-sdk>=0.41,<0.42",), ("rerun",)),
}

#: Extras the test extra leaves out: the Makefile installs them beside it (and a plain
#: ``pip install '.[test]'`` stays free of the ROS wheels).
NOT_IN_TEST = ("ros", "interfaces")
#: The test extra: every other extra, and the test tools.
TEST: tuple[str, ...] = (
    "websockets",
    "protobuf",  # the live view's scene, decoded in the tests
    "pytest",
    "pytest-xdist",  # make test: four workers on two cores (most node tests wait on DDS)
    "hypothesis",
    "scipy",
    "ruff",
    # make test: strict on crawler_ros/ (pyproject.toml); measured with 2.4.1, and a newer
    # minor may find new errors, so the minor is pinned
    "mypy>=2.4,<2.5",
    "types-PyYAML",  # the stubs mypy needs for yaml (the other libraries ship their own)
    "rosbags",
    "pymcap-cli",
    "playwright",  # drives the system's Chromium in test_view (never downloads a browser)
    "urdf-parser-py",  # robot_description, read by ROS's own URDF parser
    "xacro",  # config/ros2_control/*.xacro, expanded as a ROS install would
    "lizard",  # the C kernel's functions held to a cyclomatic complexity (test_kernel)
)
