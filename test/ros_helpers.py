"""Real ROS 2 between real processes, kept on the loopback interface.

- ``Domain`` (from ``crawler_ros.ros_env``) reserves a ROS_DOMAIN_ID no other test process
  holds (a lock file each);
- ``ros_env()`` is the environment every ROS process of the tests gets: localhost-only
  discovery, its own domain, logs in a temporary folder;
- ``NodeProcess`` starts a console script (``crawler_sim`` ...) in a subprocess and stops it;
- ``Client`` is an in-process rclpy node on its own context and domain, spun in a thread,
  with bounded waits;
- small readers of what the nodes say: ``header_ns`` (a message's stamp in nanoseconds);
  on /diagnostics ``reports`` (a node's reports), ``diagnostic`` (the newest value of one),
  ``next_reports`` (wait for more: time passed there), ``received`` (the recorder's count
  of a topic); ``fatal_line`` (the one line of a node that refused to start); ``free_port``
  for servers bound to 127.0.0.1.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from crawler_ros.ros_env import Domain
from crawler_ros.timebase import stamp_ns

__all__ = ["BIN", "Client", "Domain", "NodeProcess", "diagnostic", "fatal_line", "free_port",
           "header_ns",
           "hide_package", "next_reports", "received", "reports", "require_built", "ros_env",
           "wait_until"]

BIN = Path(sys.executable).parent


def ros_env(domain: int, log_dir: Path) -> dict[str, str]:
    """The environment of a ROS process in the tests: loopback only, its own domain."""
    env = dict(os.environ)
    env.update({
        "ROS_DOMAIN_ID": str(domain),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_STATIC_PEERS": "",
        "ROS_LOG_DIR": str(log_dir),
        "AMENT_PREFIX_PATH": env.get("AMENT_PREFIX_PATH", sys.prefix),
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "PYTHONUNBUFFERED": "1",
        "RCUTILS_LOGGING_BUFFERED_STREAM": "0",
    })
    return env


class NodeProcess:
    """A node started by its console script; output goes to a log file."""

    def __init__(self, script: str, args: Sequence[str], domain: int, log_dir: Path,
                 name: str | None = None, preexec: Callable[[], None] | None = None) -> None:
        self.log_path = log_dir / f"{name or script}.out"
        self._log = open(self.log_path, "w")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            [str(BIN / script), *args], stdout=self._log, stderr=subprocess.STDOUT,
            env=ros_env(domain, log_dir), start_new_session=True, preexec_fn=preexec)

    @property
    def output(self) -> str:
        """Everything the node printed so far."""
        return self.log_path.read_text()

    def alive(self) -> bool:
        """True while the process runs."""
        return self.proc.poll() is None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal the node and wait for it; kill it if it does not end in time."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
        self._log.close()
        return self.proc.returncode


def require_built(*packages: str) -> None:
    """The interface packages ``crawler-ros build-interfaces`` makes are importable; else
    fail under make test (CRAWLER_ROS_REQUIRE_INTERFACES=1), skip elsewhere, with the line
    that builds them."""
    import importlib

    import pytest

    from crawler_ros.interfaces import ENABLE, missing

    absent = missing(packages)
    for package in (p for p in packages if p not in absent):
        try:
            importlib.import_module(f"{package}.srv")
        except ImportError:
            absent.append(package)
    if absent:
        hint = f"{', '.join(absent)} not installed: run {ENABLE} (make does it)"
        if os.environ.get("CRAWLER_ROS_REQUIRE_INTERFACES"):
            pytest.fail(hint, pytrace=False)
        pytest.skip(hint)


def hide_package(package: str, where: Path, monkeypatch: Any) -> None:
    """The ROS processes the test starts from now on cannot import ``package`` (an install
    without it): a package of that name that raises ImportError, first on PYTHONPATH."""
    shadow = where / "hidden" / package
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text(
        f'raise ImportError("hidden by the test: an install without {package}")\n')
    monkeypatch.setenv("PYTHONPATH", str(shadow.parent))


def wait_until(predicate: Callable[[], bool], timeout: float, interval: float = 0.01) -> bool:
    """Poll ``predicate`` until it holds or ``timeout`` seconds pass (bounded)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return predicate()


def header_ns(msg: Any) -> int:
    """The stamp of a message with a ``std_msgs/Header``, in integer nanoseconds."""
    return stamp_ns(msg.header.stamp)


def reports(diags: Sequence[Any], node: str) -> list[dict[str, str]]:
    """The key/values of every status of ``node`` (a part of its name) among the
    /diagnostics messages ``diags``, oldest first: our nodes report once a second."""
    return [{kv.key: kv.value for kv in s.values} for m in list(diags) for s in m.status
            if node in s.name]


def diagnostic(diags: Sequence[Any], node: str, key: str) -> str | None:
    """The newest value of ``key`` that ``node`` reported on /diagnostics (None: not yet)."""
    return next((r[key] for r in reversed(reports(diags, node)) if key in r), None)


def next_reports(diags: Sequence[Any], node: str, count: int,
                 timeout: float = 30.0) -> list[dict[str, str]]:
    """Wait (bounded) for ``count`` more reports of ``node`` than there are now and return
    them (fewer if the time runs out): the sign that time passed on the node's side, one
    report a second of its own clock, however slow this process is."""
    seen = len(reports(diags, node))
    wait_until(lambda: len(reports(diags, node)) >= seen + count, timeout)
    return reports(diags, node)[seen:seen + count]


def received(diags: Sequence[Any], topic: str) -> int:
    """The newest count of messages received on ``topic`` that crawler_recorder reported on
    /diagnostics (-1: none yet)."""
    value = diagnostic(diags, "crawler_recorder", f"received {topic}")
    return -1 if value is None else int(value)


def fatal_line(output: str) -> str:
    """The one [FATAL] line of a node that refused to start (asserted: exactly one such
    line, and no traceback anywhere in its output)."""
    lines = [line for line in output.splitlines() if "FATAL" in line]
    assert len(lines) == 1 and "Traceback" not in output, output[-3000:]
    return lines[0]


def free_port() -> int:
    """A port no one listens on (bound to 0 on 127.0.0.1, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Client:
    """An rclpy node of the test process, on a context of its own, spun in a thread."""

    def __init__(self, domain: int, name: str = "test_client") -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.messages: dict[str, list[Any]] = {}
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def subscribe(self, msg_type: type, topic: str, depth: int = 1000,
                  callback: Callable[[Any], None] | None = None) -> list[Any]:
        """Record every message on ``topic`` (reliable); returns the live list."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        box = self.messages.setdefault(topic, [])
        self.subscriptions: dict[str, Any] = getattr(self, "subscriptions", {})

        def on_msg(msg: Any) -> None:
            with self.lock:
                box.append(msg)
            if callback is not None:
                callback(msg)

        self.subscriptions[topic] = self.node.create_subscription(
            msg_type, topic, on_msg, QoSProfile(depth=depth,
                                                reliability=ReliabilityPolicy.RELIABLE))
        return box

    def matched(self, topic: str) -> bool:
        """True once our subscription to ``topic`` is matched with a publisher."""
        return self.subscriptions[topic].get_publisher_count() > 0

    def publisher(self, msg_type: type, topic: str, depth: int = 100) -> Any:
        """A reliable publisher."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        return self.node.create_publisher(
            msg_type, topic, QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE))

    def call(self, srv_type: type, name: str, request: Any, timeout: float = 10.0) -> Any:
        """Call a service, waiting (bounded) for it to appear."""
        client = self.node.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {name} did not appear")
        future = client.call_async(request)
        if not wait_until(future.done, timeout):
            raise TimeoutError(f"service {name} did not answer")
        return future.result()

    def send_goal(self, action_type: type, name: str, goal: Any,
                  feedback: list[Any] | None = None, timeout: float = 30.0) -> Any:
        """Send an action goal, waiting (bounded) for the server and the goal's acceptance;
        returns the client goal handle. ``feedback`` collects the feedback messages.

        The goal service's answer can be lost on a loaded machine: the server answers
        before its response writer has matched this client's reader (the request came on
        endpoints discovered earlier), and DDS sends to no one. The action's status topic
        then says the goal was accepted, and the handle is made from it."""
        import weakref

        from action_msgs.msg import GoalStatusArray
        from rclpy.action import ActionClient
        from rclpy.action.client import ClientGoalHandle
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_action_status_default
        from unique_identifier_msgs.msg import UUID

        clients = self.__dict__.setdefault("action_clients", {})
        accepted: dict[bytes, Any] = self.__dict__.setdefault("accepted_goals", {})
        if name not in clients:  # deep enough for feedback after every one of many steps
            clients[name] = ActionClient(self.node, action_type, name,
                                         feedback_sub_qos_profile=QoSProfile(
                                             depth=10_000,
                                             reliability=ReliabilityPolicy.RELIABLE))
            self.node.create_subscription(
                GoalStatusArray, f"{name}/_action/status", lambda m: accepted.update(
                    (bytes(s.goal_info.goal_id.uuid), s.goal_info.stamp)
                    for s in m.status_list), qos_profile_action_status_default)
        client = clients[name]
        if not client.wait_for_server(timeout_sec=timeout):
            raise TimeoutError(f"action {name} did not appear")
        box = feedback if feedback is not None else []
        goal_id = UUID(uuid=list(os.urandom(16)))
        key = bytes(goal_id.uuid)
        future = client.send_goal_async(
            goal, feedback_callback=lambda m: box.append(m.feedback), goal_uuid=goal_id)
        answered = min(5.0, timeout)
        if wait_until(future.done, answered):
            return future.result()
        if not wait_until(lambda: future.done() or key in accepted, timeout - answered):
            raise TimeoutError(f"action {name}: the goal was not answered")
        if future.done():
            return future.result()
        response = action_type.Impl.SendGoalService.Response(accepted=True,
                                                             stamp=accepted[key])
        handle = ClientGoalHandle(client, goal_id, response)
        client._goal_handles[key] = weakref.ref(handle)  # as rclpy does with an answer
        return handle

    def result(self, handle: Any, timeout: float = 30.0) -> Any:
        """The result of a goal (``.status``, ``.result``), waiting for it (bounded). The
        result service's answer can be lost like the goal's (``send_goal``); asking for a
        result changes nothing, so it is asked again every 5 s."""
        futures: list[Any] = []
        deadline = time.monotonic() + timeout
        for _ in range(int(timeout / 5.0) + 1):  # bounded in count and in time
            futures.append(handle.get_result_async())
            left = deadline - time.monotonic()
            if wait_until(lambda: any(f.done() for f in futures), min(5.0, max(left, 0.0))):
                return next(f for f in futures if f.done()).result()
            if time.monotonic() >= deadline:
                break
        raise TimeoutError("the goal's result did not come")

    def set_parameters(self, node_name: str, params: dict[str, Any],
                       timeout: float = 10.0) -> list[Any]:
        """Set parameters of another node through its parameter service, one call each."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        results = []
        for name, value in params.items():
            req = SetParameters.Request()
            req.parameters = [Parameter(name, value=value).to_parameter_msg()]
            results.append(self.call(SetParameters, f"{node_name}/set_parameters", req,
                                     timeout).results[0])
        return results

    def count(self, topic: str) -> int:
        """How many messages arrived on ``topic``."""
        with self.lock:
            return len(self.messages.get(topic, []))

    def last(self, topic: str) -> Any:
        """The newest message on ``topic`` (or None)."""
        with self.lock:
            box = self.messages.get(topic, [])
            return box[-1] if box else None

    def close(self) -> None:
        """Stop spinning and shut the context down."""
        self._stop = True
        self._thread.join(timeout=5)
        self.node.destroy_node()
        self.context.try_shutdown()


#: The crawler of the node tests' default parameters, as a schedule file writes it.
CRAWLER = {"stiffness": [1.0, 1.0], "rest_length": [1.0, 1.0], "friction_forward": 1.0,
           "friction_backward": 1.5}


def simulate_json(steps: list[dict[str, Any]], path: Path) -> dict[str, Any]:
    """``crawler-ros simulate PATH --json`` of ``steps`` on CRAWLER, as a user would run it."""
    import json

    import yaml

    path.write_text(yaml.safe_dump({"crawler": CRAWLER, "schedule": steps}))
    out = subprocess.run([str(Path(sys.executable).with_name("crawler-ros")), "simulate",
                          str(path), "--json"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)
