"""crawler_ros: pip-installable, and an ament_python package for colcon."""

from glob import glob

from setuptools import Extension, find_packages, setup

PACKAGE = "crawler_ros"

ROS = [
    "ros-jazzy-rclpy[fastrtps]",
    "ros-jazzy-std-msgs",
    "ros-jazzy-geometry-msgs",
    "ros-jazzy-sensor-msgs",
    "ros-jazzy-visualization-msgs",
    "ros-jazzy-std-srvs",
    "ros-jazzy-rosgraph-msgs",
    "ros-jazzy-diagnostic-msgs",
    "ros-jazzy-builtin-interfaces",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    description="Exact simulator of a bio-inspired crawler, with ROS 2 nodes and MCAP tools",
    license="Apache-2.0",
    python_requires=">=3.10",
    packages=find_packages(exclude=["test", "test.*", "bench"]),
    package_data={PACKAGE: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["numpy", "pyyaml", "mcap>=1.1"],
    extras_require={
        "ros": ROS,
        "plot": ["matplotlib"],
        "test": [
            "pytest",
            "hypothesis",
            "scipy",
            "ruff",
            "mcap-ros2-support",
            "rosbags",
            "pymcap-cli",
        ],
    },
    # the solver's compiled kernel; optional: without a C compiler the Python solver runs
    ext_modules=[Extension(
        f"{PACKAGE}.model._kernel", [f"{PACKAGE}/model/_kernel.c"],
        extra_compile_args=["-O2", "-ffp-contract=off"], optional=True)],
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "crawler-ros = crawler_ros.cli.main:main",
            "crawler_sim = crawler_ros.nodes.sim_node:main",
            "crawler_gait = crawler_ros.nodes.gait_node:main",
            "crawler_recorder = crawler_ros.nodes.recorder_node:main",
            "crawler_replay = crawler_ros.nodes.replay_node:main",
        ],
    },
)
