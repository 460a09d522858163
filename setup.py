"""crawler_ros: pip-installable, and an ament_python package for colcon.

Every module imported at run time by the core (model, bag tools, CLI) is in
``install_requires``; the rest is an extra, and a command that needs one it lacks says which
in one line (``crawler_ros.cli.main``). package.xml declares the same for rosdep.
"""

from glob import glob
from pathlib import Path

from setuptools import Extension, find_packages, setup

PACKAGE = "crawler_ros"
VERSION = "0.1.0"  # == package.xml and crawler_ros.__version__ (test_packaging checks)

#: ROS 2 Jazzy from PyPI (cp310-cp313 x86_64); unpinned ros-* names resolve to newer distros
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
    "ros-jazzy-rcl-interfaces",
    "ros-jazzy-trajectory-msgs",
]
PLOT = ["matplotlib"]
#: The compiled solver: a thin CPython binding (model/_kernel*.c) over the plain-C solver in
#: model/csrc/ (no Python.h there).
KERNEL = [f"{PACKAGE}/model/_kernel.c", f"{PACKAGE}/model/_kernel_batch.c",
          *sorted(glob(f"{PACKAGE}/model/csrc/*.c"))]
KERNEL_HEADERS = [f"{PACKAGE}/model/_kernel.h", *sorted(glob(f"{PACKAGE}/model/csrc/*.h"))]
SWEEP = ["dask>=2026.8", "distributed>=2026.8", "pyarrow>=26"]
LIVE = ["foxglove-sdk>=0.30.3,<0.31"]  # pre-1.0: measured with 0.30.3

setup(
    name=PACKAGE,
    version=VERSION,
    description="Exact simulator of a bio-inspired crawler, with ROS 2 nodes and MCAP tools",
    long_description=Path(__file__).with_name("README.md").read_text(encoding="utf-8"),
    long_description_content_type="text/markdown",
    license="Apache-2.0",
    license_files=["LICENSE"],
    maintainer="crawler_ros maintainers",
    maintainer_email="maintainers@users.noreply.crawlerros.example",
    python_requires=">=3.11",
    classifiers=[
        "License :: OSI Approved :: Apache Software License",
        "Programming Language :: Python :: 3",
        "Programming Language :: Python :: 3.11",
        "Topic :: Scientific/Engineering :: Physics",
    ],
    packages=find_packages(exclude=["test", "test.*", "bench"]),
    package_data={PACKAGE: ["py.typed", "model/_kernel.pyi"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/config/sweeps", sorted(glob("config/sweeps/*.yaml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.xml"))),
    ],
    # lz4 and zstandard come with mcap, but the bag reader imports them itself
    install_requires=["numpy", "pyyaml", "mcap>=1.1", "mcap-ros2-support>=0.5", "lz4",
                      "zstandard"],
    extras_require={
        "ros": ROS,
        "plot": PLOT,
        "sweep": SWEEP,
        "live": LIVE,
        "test": [
            *PLOT,
            *SWEEP,
            *LIVE,
            "websockets",
            "protobuf",  # the live view's scene, decoded in the tests
            "pytest",
            "pytest-xdist",  # make test: two workers (most node tests wait on DDS)
            "hypothesis",
            "scipy",
            "ruff",
            "rosbags",
            "pymcap-cli",
        ],
    },
    # the compiled solver; optional so that a machine without a C compiler still installs the
    # bag tools (simulating then says in one line what to install)
    ext_modules=[Extension(
        f"{PACKAGE}.model._kernel", KERNEL,
        depends=KERNEL_HEADERS, extra_compile_args=["-O2", "-ffp-contract=off"],
        optional=True)],
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "crawler-ros = crawler_ros.cli.main:main",
            "crawler_sim = crawler_ros.nodes.launcher:sim",
            "crawler_gait = crawler_ros.nodes.launcher:gait",
            "crawler_recorder = crawler_ros.nodes.launcher:recorder",
            "crawler_replay = crawler_ros.nodes.launcher:replay",
            "crawler_foxglove = crawler_ros.nodes.launcher:foxglove",
        ],
    },
)
