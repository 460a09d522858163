"""Shared test set-up: the test folder is importable; ROS processes stay on loopback."""

from __future__ import annotations

import os
import signal
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

# Four test workers share two cores: a BLAS thread pool in each test process and each
# program it starts would only compete with them (set before numpy is imported)
for _threads in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_threads, "1")

# every ROS process of the tests, this one included, stays on the loopback interface
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_LOG_DIR", str(Path(tempfile.gettempdir()) / "crawler_ros_logs"))

# The tests stop the programs they start with SIGINT, SIGTERM and SIGHUP, and a program keeps
# a stop signal ignored when it starts ignored (as nohup wants). A suite started with them
# ignored (a background job of a non-interactive shell, `nohup make test`) would pass
# that on to every child: the tests' children start with the default dispositions.
for _sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
    if signal.getsignal(_sig) == signal.SIG_IGN:
        signal.signal(_sig, signal.default_int_handler if _sig == signal.SIGINT
                      else signal.SIG_DFL)


def pytest_configure(config: pytest.Config) -> None:
    """A CRAWLER_ROS_DOMAINS that is no range of domain IDs stops the run in one line."""
    from crawler_ros.ros_env import DomainRangeError, domain_range

    try:
        domain_range()
    except DomainRangeError as e:
        raise pytest.UsageError(str(e)) from None


@pytest.fixture
def domain() -> Iterator[int]:
    """A ROS_DOMAIN_ID of this test's own."""
    from ros_helpers import Domain

    d = Domain()
    os.environ["ROS_DOMAIN_ID"] = str(d.id)
    yield d.id
    d.close()


@pytest.fixture
def client(domain: int) -> Iterator[object]:
    """An in-process rclpy node on the test's domain."""
    pytest.importorskip("rclpy")
    from ros_helpers import Client

    c = Client(domain)
    yield c
    c.close()


@pytest.fixture
def launch(domain: int, tmp_path: Path) -> Iterator[Callable[..., object]]:
    """Start console-script nodes on the test's domain; all are stopped at the end."""
    from ros_helpers import NodeProcess

    started: list[NodeProcess] = []

    def start(script: str, *args: str, name: str | None = None,
              preexec: Callable[[], None] | None = None) -> NodeProcess:
        proc = NodeProcess(script, args, domain, tmp_path, name, preexec)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop()
