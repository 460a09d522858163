"""crawler_ros: pip-installable, and an ament_python package for colcon.

Every module imported at run time by the core (model, bag tools, CLI) is in
``install_requires``; the rest is an extra, and a command that needs one it lacks says which
in one line (``crawler_ros.cli.main``). package.xml declares the same for rosdep.
"""

import importlib.util
from glob import glob
from pathlib import Path
from types import ModuleType

from setuptools import Extension, find_packages, setup

PACKAGE = "crawler_ros"
VERSION = "0.1.0"  # == package.xml and crawler_ros.__version__ (test_packaging checks)

#: The compiled solver: a thin CPython binding (model/_kernel*.c) over the plain-C solver in
#: model/csrc/ (no Python.h there).
KERNEL = [f"{PACKAGE}/model/_kernel.c", f"{PACKAGE}/model/_kernel_batch.c",
          *sorted(glob(f"{PACKAGE}/model/csrc/*.c"))]
KERNEL_HEADERS = [f"{PACKAGE}/model/_kernel.h", *sorted(glob(f"{PACKAGE}/model/csrc/*.h"))]


def _requirements() -> ModuleType:
    """crawler_ros/requirements.py, the one list of dependencies, read before installing."""
    spec = importlib.util.spec_from_file_location(
        "crawler_ros_requirements", Path(__file__).with_name(PACKAGE) / "requirements.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


REQ = _requirements()
EXTRAS = {name: list(pip) for name, (_what, pip, _modules) in REQ.EXTRAS.items()}
EXTRAS["test"] = [*(r for name in EXTRAS if name not in REQ.NOT_IN_TEST for r in EXTRAS[name]),
                   *REQ.TEST]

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
    # the interface definitions crawler-ros build-interfaces builds, and its CMake fix-ups
    package_data={PACKAGE: ["py.typed", "model/_kernel.pyi"],
                  f"{PACKAGE}.interfaces": ["cmake/*.cmake", "definitions/COLCON_IGNORE",
                                            "definitions/*/package.xml",
                                            "definitions/*/CMakeLists.txt",
                                            "definitions/*/*/*.msg", "definitions/*/*/*.srv",
                                            "definitions/*/*/*.action"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/config/sweeps", sorted(glob("config/sweeps/*.yaml"))),
        (f"share/{PACKAGE}/config/ros2_control", sorted(glob("config/ros2_control/*"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.xml"))),
    ],
    install_requires=list(REQ.RUNTIME.values()),
    extras_require=EXTRAS,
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
