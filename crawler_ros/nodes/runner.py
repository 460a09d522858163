"""What every node shares: ``main()`` (init, spin, clean shutdown on a stop signal),
teardown, and its parameters: declared from the node's table (a name given to the node that
is none of its parameters refused, with the closest one named), validated in the on-set
callback, applied in the post-set callback (the split ros2/demos use)."""

from __future__ import annotations

import contextlib
import difflib
import os
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Protocol, TypedDict, TypeVar, runtime_checkable

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from .. import documents, stopping, timebase
from ..documents import DocumentError, Policy
from ..model import ModelError
from ..oneline import cut, line
from ..parameters import ConfigError, ParamTable, Values
from ..ros_env import environment_problem
from ..tables import TABLES
from .launcher import early_exit

T = TypeVar("T")

#: How long a node looks at the graph for a namesake before it starts (discovery settles),
#: and until when after its start a namesake found late still makes it refuse.
NAME_CHECK_S = 0.5
NAME_WINDOW_S = 30.0


class StartupError(RuntimeError):
    """A node that must not start (a name clash, ...): one line, exit 2."""


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None,
             events: bool | Callable[[Node], bool] = False,
             table: ParamTable | None = None) -> int:
    """Create the node, spin it until it is done or a stop signal comes, tear down cleanly.

    ``args`` is the whole command line (program name first; default ``sys.argv``). With the
    node's ``table``, ``-h`` / ``--help`` prints its help and returns 0 without starting
    anything, and a stray argument or a bad ROS environment is refused (exit 2).

    Stop signals (SIGINT, SIGTERM, SIGHUP: ``crawler_ros.stopping``) are ours, never rclpy's
    (whose handler shuts the context down under the node's feet): from rclpy's init to the
    end they are only noted, and the loop that spins the node stops between two callbacks,
    so that ``destroy`` finishes the node's files (a bag is closed, readable). Exit status:
    a node stopped once it is built (a signal during its construction lets it finish
    first) ends normally (0, as launch and service managers expect of a node they stop),
    unless the signal cut short work that has an end (the node's ``unfinished()`` says
    what: a finite gait, ...): one line and 128 + the signal's number, as for a signal
    that came before the node was built (importing, rclpy's init).

    Default executor: rclpy's SingleThreadedExecutor. ``events`` (True, or a predicate on
    the constructed node) selects the EventsExecutor, measured here to keep up with 10k
    msg/s where the other loses above ~3k; it holds the GIL while it spins and does not wake
    up for signals, so every executor is driven by ``spin_once`` with a timeout (the
    EventsExecutor only for nodes without Python threads of their own while it spins). A
    configuration error while constructing the node (ConfigError, ModelError) is reported
    on one line and exits with status 2; so does a node's own ``exit_code`` once it sets
    ``done``.
    """
    argv = list(sys.argv if args is None else args)
    _started_with[:] = argv  # for declare(): where the node's parameters came from
    name = table.node if table is not None else "node"
    if table is not None:
        code = early_exit(table, argv[1:])
        if code is not None:
            return code
    problem = environment_problem()
    if problem is not None:
        print(f"[FATAL] {name}: bad ROS environment: {problem}", file=sys.stderr)
        return 2
    with stopping.installed(), stopping.deferred():
        code, up, cut_short = _run(factory, argv, events, name)
    signum = stopping.requested()
    if code is not None or signum is None:
        return code or 0
    how = f"[{name}] stopped by {stopping.signal_name(signum)}"
    if up and not cut_short:
        return 0  # a node stopped: its normal end (its own close() says what it did)
    print(f"{how}: {cut_short}" if up else f"{how} during start-up", flush=True)
    return stopping.exit_status(signum)


def _run(factory: Callable[[], Node], argv: list[str], events: bool | Callable[[Node], bool],
         name: str) -> tuple[int | None, bool, str]:
    """init, construct, spin, destroy, with stop signals deferred: (the exit code if the
    node's own, whether it was up, what a stop signal cut short)."""
    try:
        with _rcl_lines_held():
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as e:  # rcl's argument parser (-p regex:=[a): one line, not its trace
        reason = (str(e).strip().splitlines() or [type(e).__name__])[-1]
        print(f"[FATAL] {name}: invalid arguments: {line(reason)}", file=sys.stderr)
        return 2, False, ""
    node = None
    code: int | None = None
    up, cut_short = False, ""
    try:
        if stopping.requested() is None:  # never build what is being stopped
            # built is up, whatever came meanwhile: its threads may already publish
            node = factory()
            up = True
        if node is not None:
            use_events = events(node) if callable(events) else events
            executor = _events_executor() if use_events else SingleThreadedExecutor()
            executor.add_node(node)
            done = getattr(node, "done", None)  # a threading.Event: the node's work is over
            while (stopping.requested() is None and rclpy.ok()
                   and not (done is not None and done.is_set())):
                executor.spin_once(timeout_sec=0.1)
            if done is not None and done.is_set():
                code = int(getattr(node, "exit_code", 0))
            elif stopping.requested() is not None:
                unfinished = getattr(node, "unfinished", None)
                cut_short = unfinished() if unfinished is not None else ""
    except (ConfigError, ModelError) as e:
        print(f"[FATAL] {name}: invalid parameters: {line(str(e))}", file=sys.stderr)
        code = 2
    except StartupError as e:
        print(f"[FATAL] {name}: {e}", file=sys.stderr)
        code = 2
    except ExternalShutdownException:
        pass  # the context was shut down by someone else: the end
    finally:
        if node is not None:
            destroy(node)
        rclpy.try_shutdown()
    return code, up, cut_short


@contextlib.contextmanager
def _rcl_lines_held() -> Iterator[None]:
    """What rcl writes to stderr while it parses the arguments (its own "[ERROR] [rcl]:
    Failed to parse global arguments" and rcutils' truncation notes, before rclpy raises)
    is held back: on success it is written out as it was; on failure the [FATAL] line says
    it all, in one line."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no stderr to hold
        yield
        return
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        failed = True
        try:
            yield
            failed = False
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if not failed:
                held.seek(0)
                sys.stderr.buffer.write(held.read(1 << 20))
                sys.stderr.flush()


class NameGuard:
    """Refuse to run next to a node of the same name and namespace: two namesakes interleave
    their topics and share their services.

    At start the graph is watched for NAME_CHECK_S (bounded) while discovery settles: a
    namesake raises StartupError. Discovery can be slower than that on a busy machine, so
    each guarded node also says on ``~/instance`` (latched) when it started and who it is;
    ``check()`` (a timer) compares: the newer of two namesakes ends itself while it is within
    NAME_WINDOW_S of its start (one [FATAL] line, ``node.done`` set, exit code 2), the older
    one (or a newcomer found later) says so loudly, once. Within that window, and for as long
    after a newer namesake is heard, ``check()`` says it again each time: a latched sample
    that DDS did not hand to a late subscriber (seen here on a loaded machine: the newer
    node ran on, never told) comes with the next one.
    """

    def __init__(self, node: Node) -> None:
        from std_msgs.msg import String

        from .qos import LATCHED

        self.node = node
        self.started = time.monotonic()
        self.me = (time.time_ns(), f"{socket.gethostname()}:{os.getpid()}")
        self.older: str | None = None
        self.newer: str | None = None
        self.newer_at = 0.0  # when a newer namesake was first heard
        self.said = False
        me = (node.get_name(), node.get_namespace())
        self.full = node.get_fully_qualified_name()
        deadline = time.monotonic() + NAME_CHECK_S
        while time.monotonic() < deadline:
            if sum(1 for n in node.get_node_names_and_namespaces() if tuple(n) == me) > 1:
                raise StartupError(self._refusal())
            time.sleep(0.05)
        self.pub = node.create_publisher(String, "~/instance", LATCHED)
        self.announcement = String(data=f"{self.me[0]} {self.me[1]}")
        self.pub.publish(self.announcement)
        node.create_subscription(String, "~/instance", self._heard, LATCHED)

    def _refusal(self) -> str:
        return (f"another node named {self.full} is running on this ROS domain: refusing to "
                "start (rename: --ros-args -r __node:=NAME, or -r __ns:=/NAMESPACE)")

    def _heard(self, msg: object) -> None:
        stamp, _, who = str(getattr(msg, "data", ""))[:200].partition(" ")
        if not stamp.isdigit() or (int(stamp), who) == self.me:
            return
        if (int(stamp), who) < self.me:
            self.older = who
        else:
            if self.newer is None:
                self.newer_at = time.monotonic()
            self.newer = who

    def check(self) -> None:
        """End this node if an older namesake exists and we are new; else say so once."""
        now = time.monotonic()
        if now - self.started < NAME_WINDOW_S or (
                self.newer is not None and now - self.newer_at < NAME_WINDOW_S):
            self.pub.publish(self.announcement)  # until the newer one has surely heard it
        if self.said or not (self.older or self.newer):
            return
        self.said = True
        node = self.node
        if self.older and time.monotonic() - self.started < NAME_WINDOW_S and \
                isinstance(node, EndingNode):
            print(f"[FATAL] {node.get_name()}: {self._refusal()}", file=sys.stderr,
                  flush=True)
            node.exit_code = 2
            node.done.set()
            return
        self.node.get_logger().error(
            f"another node named {self.full} ({self.older or self.newer}) is on this ROS "
            "domain: its topics and services mix with ours; stop one of them")


def ros_duration(seconds: float) -> Duration:
    """An rclpy Duration of ``seconds`` (waits and timeouts of rclpy calls)."""
    return Duration(nanoseconds=timebase.to_ns(seconds))


def destroy(node: Node) -> None:
    """Stop what the node runs itself (its ``close()``, if any), then destroy it."""
    close = getattr(node, "close", None)
    if close is not None:
        close()
    node.destroy_node()


def parameter_values(node: Node, names: Iterable[str],
                     changes: Sequence[Parameter] = ()) -> dict[str, object]:
    """The values of the parameters ``names``, with ``changes`` (a pending set) applied."""
    values = {name: node.get_parameter(name).value for name in names}
    for p in changes:
        values[p.name] = p.value
    return values


@runtime_checkable
class EndingNode(Protocol):
    """A node that can end itself: ``run_node`` returns ``exit_code`` once ``done`` is set."""

    done: threading.Event
    exit_code: int


class NodeOptions(TypedDict, total=False):
    """The keyword arguments of rclpy's ``Node`` that a crawler_ros node passes on (the demo
    runs the nodes in one process with ``parameter_overrides``)."""

    context: Context | None
    cli_args: list[str] | None
    namespace: str | None
    parameter_overrides: list[Parameter] | None


def declare(node: Node, table: ParamTable) -> Values:
    """Declare every parameter of ``table``; return their start-up values, checked.

    Descriptors are dynamically typed so that a value of the wrong type reaches our check
    (one line naming the parameter, the expected type and the value) instead of rclpy's
    traceback, and so that ``rate:=100`` is accepted for a double. A name given to this
    node that it does not declare (``-p rat:=10``) is refused (``unknown_parameters``).
    Raises ConfigError.
    """
    for p in table:
        node.declare_parameter(p.name, p.default, ParameterDescriptor(
            name=p.name, description=p.description, additional_constraints=p.constraints,
            read_only=p.read_only, dynamic_typing=True))
    unknown_parameters(node, table)
    return table.check(parameter_values(node, table.names()))


#: The command line the node was started with (run_node sets it; declare reads it).
_started_with: list[str] = []
#: A params file is read a second time, here, to see which section a name came from.
PARAMS_FILE = Policy("--params-file", 16 * 1024 * 1024, 1_000_000, 64)
#: Every parameter some crawler_ros node has: a name in a shared section that is none of
#: them is a typo whichever node it was meant for.
ANY_NODE = frozenset([*(name for t in TABLES.values() for name in t.names()), "use_sim_time"])


def unknown_parameters(node: Node, table: ParamTable) -> None:
    """Refuse (ConfigError) a parameter given to this node that it does not declare.

    rclpy keeps every override it hands to a node, from every source, in the node's
    parameter overrides: ``-p NAME:=VALUE``, the sections of ``--params-file`` files that
    match the node, and the constructor's ``parameter_overrides``. A name there that the
    node has not declared would be ignored without a word. Addressed to this node, and
    refused with the closest declared name: every ``-p`` name (a node process of ours holds
    one node), a section that names the node (``crawler_sim:``, ``/robot1/crawler_sim:``,
    ``/**/crawler_sim:``) and the constructor's overrides. A wildcard section (``/**``,
    ``/*``, ``/robot1/*``: what ``ros2 launch`` writes a ``<param>`` into too) may hold
    parameters of other nodes: a name there is only warned about, in one line, if no
    crawler_ros node has it.
    """
    # rclpy has no public accessor for the overrides a node was given (Jazzy)
    given = getattr(node, "_parameter_overrides", {})
    unknown = sorted(n for n in given if not node.has_parameter(n))
    if not unknown:
        return
    flagged, shared = _given_to(node.get_fully_qualified_name(), _started_with)
    addressed = [n for n in unknown if n not in shared or n in flagged]
    declared = [*table.names(), "use_sim_time"]  # rclpy's own, declared on every node
    if addressed:
        first = addressed[0]
        close = difflib.get_close_matches(first, declared, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        more = addressed[1:]
        also = f"also unknown: {', '.join(repr(cut(n, 60)) for n in more[:5])}" \
               f"{' ...' if len(more) > 5 else ''}; " if more else ""
        raise ConfigError(first, f"not a parameter of {table.node}{hint} ({also}"
                                 f"`{table.node} --help` lists its parameters)")
    stray = [n for n in unknown if n not in ANY_NODE]
    if stray:
        names = ", ".join(repr(cut(n, 60)) for n in stray[:5])
        close = difflib.get_close_matches(stray[0], sorted(ANY_NODE), n=1)
        node.get_logger().warning(
            f"ignoring {names}{' ...' if len(stray) > 5 else ''} in a shared params-file "
            "section (/**): no crawler_ros node has such a parameter"
            f"{f' (did you mean {close[0]!r}?)' if close else ''}")


def _given_to(fqn: str, argv: Sequence[str]) -> tuple[set[str], set[str]]:
    """Names addressed to the node ``fqn`` by ``argv`` (``-p``, its own params-file
    sections), and names given in wildcard sections (which may be other nodes')."""
    own: set[str] = set()
    shared: set[str] = set()
    for flag, value in _ros_options(argv):
        if flag in ("-p", "--param"):
            target, _, name = value.partition(":=")[0].rpartition(":")
            if not target or _section_matches(target, fqn):
                own.add(name)
        elif flag == "--params-file":
            for section, names in _params_file_sections(value):
                last = section.rstrip("/").rpartition("/")[2]
                if last in ("*", "**"):
                    shared.update(names)
                elif _section_matches(section, fqn):
                    own.update(names)
    return own, shared


def _ros_options(argv: Sequence[str]) -> list[tuple[str, str]]:
    """(flag, value) of the ``-p``/``--param``/``--params-file`` options in the ROS
    arguments of ``argv`` (between each ``--ros-args`` and the next ``--``)."""
    out: list[tuple[str, str]] = []
    inside = False
    args = list(argv)
    i = 0
    while i < len(args):
        a = args[i]
        if a == "--ros-args":
            inside = True
        elif a == "--":
            inside = False
        elif inside and a in ("-p", "--param", "--params-file") and i + 1 < len(args):
            out.append((a, args[i + 1]))
            i += 1
        i += 1
    return out


def _section_matches(section: str, fqn: str) -> bool:
    """Whether a params-file section name (``/**/crawler_sim``) names the node ``fqn``:
    ``*`` stands for one name of the path, ``**`` for any number (rcl's wildcards)."""
    pattern = [t for t in ("/" + section.lstrip("/")).split("/") if t]
    names = [t for t in fqn.split("/") if t]

    def match(i: int, j: int) -> bool:
        if i == len(pattern):
            return j == len(names)
        if pattern[i] == "**":
            return any(match(i + 1, k) for k in range(j, len(names) + 1))
        return j < len(names) and pattern[i] in ("*", names[j]) and match(i + 1, j + 1)

    return len(pattern) <= 64 and match(0, 0)


def _params_file_sections(path: str) -> list[tuple[str, list[str]]]:
    """(section, parameter names) of a params file: a section is the path of keys down to
    a ``ros__parameters`` mapping; nested mappings below it are dotted names."""
    try:
        data = documents.load(path, PARAMS_FILE)
    except (OSError, DocumentError) as e:
        raise ConfigError("--params-file", f"{cut(path)}: {e}") from None
    out: list[tuple[str, list[str]]] = []
    todo: list[tuple[list[str], object]] = [([], data)]
    while todo:  # no recursion: the nesting is bounded by the policy
        path_keys, value = todo.pop()
        if not isinstance(value, dict):
            continue
        for key, item in value.items():
            if key == "ros__parameters":
                out.append(("/".join(path_keys) or "/", _dotted(item)))
            else:
                todo.append(([*path_keys, str(key)], item))
    return out


def _dotted(value: object) -> list[str]:
    names: list[str] = []
    todo: list[tuple[str, object]] = [("", value)]
    while todo:
        prefix, item = todo.pop()
        if isinstance(item, dict):
            todo.extend((f"{prefix}{k}.", v) for k, v in item.items())
        elif prefix:
            names.append(prefix[:-1])
    return names


def watch(node: Node, table: ParamTable, validate: Callable[[Values], T],
          apply: Callable[[T], None]) -> None:
    """Run-time parameter changes: ``validate`` the whole new set in the on-set callback
    (reject with the reason, logged), ``apply`` its result in the post-set callback.

    ``validate`` gets every table parameter checked, plus any other parameter being set
    (``use_sim_time``) by name; it raises ConfigError or ModelError to refuse.
    """
    pending: list[T] = []

    def on_set(changes: list[Parameter]) -> SetParametersResult:
        names = cut(", ".join(p.name for p in changes))
        try:
            for p in changes:
                if p.name in table and table[p.name].read_only:
                    raise ConfigError(p.name, "is read-only while the node runs")
            values = parameter_values(node, table.names(), changes)
            checked = table.check(values)
            checked.update((p.name, p.value) for p in changes if p.name not in table)
            result = validate(checked)
        except (ConfigError, ModelError) as e:
            node.get_logger().warn(f"rejected parameter change ({names}): {e}")
            return SetParametersResult(successful=False, reason=str(e))
        pending[:] = [result]
        return SetParametersResult(successful=True)

    def post_set(changes: list[Parameter]) -> None:
        if pending:
            apply(pending.pop())
            node.get_logger().info(
                f"parameters changed: {', '.join(p.name for p in changes)}")

    def pre_set(changes: list[Parameter]) -> list[Parameter]:
        # rclpy refuses read-only parameters itself, before on_set: log those here
        names = cut(", ".join(p.name for p in changes))
        for p in changes:
            if p.name in table and table[p.name].read_only:
                error = ConfigError(p.name, "is read-only while the node runs")
                node.get_logger().warn(f"rejected parameter change ({names}): {error}")
                break
        return changes

    node.add_pre_set_parameters_callback(pre_set)
    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)


def _events_executor() -> Executor:
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()
