"""``crawler_foxglove``: a running crawler (or a replay) served to Foxglove, live.

``LiveBridge`` does the work on any rclpy node (the node's executor delivers the ROS side;
the Foxglove SDK's own threads serve the WebSocket clients): every forwarded topic as it is
received (cdr, ros2msg schema), the 3D scene at ``scene_rate``, ``/clock`` as the server time,
the simulator's parameters (read through its parameter services, kept fresh from
``/parameter_events``, set through a real parameter client) and its services. What a client
sends is checked before anything reaches ROS, and every failure goes back to that client as
one line (a status message, or the service call's failure), never as an exception here.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Sequence
from typing import Any

import foxglove
from foxglove import Channel, MessageSchema, Schema, Service, ServiceRequest, ServiceSchema
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.websocket import Capability, ServerListener, StatusLevel
from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from .. import dialect, timebase
from ..bag.msgdefs import MessageDefinitionError, message_definition
from ..live import channels, sdklog
from ..live.params import MAX_REQUEST, ParameterMap, to_foxglove
from ..live.scene import SceneBuilder
from ..live.services import (
    SIM_SERVICES,
    RequestError,
    ServiceKind,
    parse_request,
    response_payload,
)
from ..model import ModelError, params_from_dict
from ..parameters import ConfigError, Kind
from ..tables import FOXGLOVE
from .message_types import message_class, service_class
from .qos import LATCHED, PARAMETER_EVENTS, VIEW
from .runner import declare, run_node

_ROS_TYPE = {Kind.DOUBLE: Parameter.Type.DOUBLE, Kind.INTEGER: Parameter.Type.INTEGER,
             Kind.BOOL: Parameter.Type.BOOL, Kind.STRING: Parameter.Type.STRING,
             Kind.DOUBLE_ARRAY: Parameter.Type.DOUBLE_ARRAY,
             Kind.STRING_ARRAY: Parameter.Type.STRING_ARRAY}
#: Rejection reasons reported per set request (the rest are counted).
MAX_REASONS = 8
#: Housekeeping (time, parameter prefetch) runs at least this often, in Hz.
MIN_TICK = 5.0


class _Listener(ServerListener):
    """The SDK's callbacks, handed to the bridge (which never raises out of them)."""

    def __init__(self, bridge: LiveBridge) -> None:
        self.bridge = bridge

    def on_get_parameters(self, client: Any, param_names: list[str],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        return self.bridge.get_parameters(param_names)

    def on_set_parameters(self, client: Any, parameters: list[foxglove.Parameter],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        return self.bridge.set_parameters(parameters)

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.bridge.on_subscribe(str(channel.topic))


class LiveBridge:
    """Serve the crawler in ``namespace`` to Foxglove on ``ws://host:port``, through ``node``.

    ``node`` is any rclpy node spun by an executor (``crawler_foxglove``'s own, or a node
    added to the demo's executor); the bridge creates its subscriptions, clients and timer
    on it, and must not be called from that executor while it waits on the simulator (it
    never does: the waits run on the SDK's threads). ``close()`` stops the server. Raises
    ConfigError (one line) for a bad namespace, node name, or a port it cannot listen on.
    """

    def __init__(self, node: Node, namespace: str = "", host: str = "127.0.0.1",
                 port: int = 8765, scene_rate: float = 20.0, sim_node: str = "crawler_sim",
                 call_timeout: float = 3.0) -> None:
        self.node = node
        self.log = node.get_logger()
        self.namespace = channels.namespace(namespace, node.get_namespace())
        sim = channels.node_name(sim_node)
        self.sim = channels.resolve(self.namespace, sim)
        self.params = ParameterMap(self.sim)
        self.call_timeout = float(call_timeout)
        self._lock = threading.Lock()
        self._values: dict[str, object] = {}
        self._have_values = threading.Event()
        self._fetching = 0.0  # monotonic time before which no new prefetch is sent
        self._clock_ns: int | None = None
        #: wall time goes to the clients only once no /clock has come for this long
        self._wall_time_after = time.monotonic() + 1.0
        self._latest: dict[str, bytes] = {}
        #: set once a client has subscribed to a channel (the demo waits for a viewer)
        self.subscribed = threading.Event()
        self._last_scene: tuple[int, bytes, bytes, bytes] | None = None
        self._scene = SceneBuilder()
        sdklog.install()
        self.ctx = foxglove.Context()
        ns = self.namespace
        self.topics = {"legs": channels.resolve(ns, dialect.LEGS),
                       "segments": channels.resolve(ns, dialect.SEGMENTS),
                       "regime": channels.resolve(ns, dialect.REGIME),
                       "model": channels.resolve(ns, dialect.MODEL)}
        self.channels: dict[str, Channel] = {}
        self._latched: set[str] = set()
        # what the SDK's callbacks use exists before the server starts; the subscriptions
        # (whose callbacks use the server) come after it
        self.param_client = AsyncParameterClient(node, self.sim)
        self.service_clients = {
            name: node.create_client(service_class(kind.type_name), f"{self.sim}/{name}")
            for name, kind in SIM_SERVICES.items()}
        services = [self._service(name, kind) for name, kind in SIM_SERVICES.items()]
        try:
            self.server = foxglove.start_server(
                name="crawler_foxglove", host=host, port=port,
                capabilities=[Capability.Parameters, Capability.Services, Capability.Time],
                server_listener=_Listener(self), supported_encodings=["json"],
                services=services, context=self.ctx)
        except (RuntimeError, OSError, ValueError) as e:
            raise ConfigError("port", f"cannot listen on {host}:{port}: "
                                      f"{str(e).splitlines()[0][:120]}") from None
        for topic, f in channels.forwarded_topics(ns, sim):
            self._forward(topic, f)
        self.scene_channel = SceneUpdateChannel(channels.resolve(ns, channels.SCENE_TOPIC),
                                                context=self.ctx)
        self.transforms_channel = FrameTransformsChannel(
            channels.resolve(ns, channels.TRANSFORMS_TOPIC), context=self.ctx)
        node.create_subscription(Clock, "/clock", self._on_clock, VIEW)
        node.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event,
                                 PARAMETER_EVENTS)
        self.host, self.port = host, self.server.port
        self.scene_rate = float(scene_rate)
        tick = self.scene_rate if self.scene_rate > 0 else MIN_TICK
        self._timer = node.create_timer(1.0 / max(tick, MIN_TICK), self._tick,
                                        clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self._scene_period_ns = timebase.period_ns(self.scene_rate) if self.scene_rate > 0 else 0
        self._next_scene = 0
        if not channels.is_loopback(host):
            self.log.warn(
                f"listening on {host}:{self.port}, beyond this machine: anyone who can reach "
                f"the port sees the run, sets {self.sim}'s parameters and calls its services")

    # -- what the bridge serves ----------------------------------------------------------------

    @property
    def url(self) -> str:
        """The address to open in Foxglove (Open connection -> Foxglove WebSocket)."""
        return f"ws://{self.host}:{self.port}"

    def app_url(self) -> str | None:
        """A link that opens this server in the Foxglove web app."""
        return self.server.app_url()

    def close(self) -> None:
        """Stop the server and the timer (the subscriptions go with the node)."""
        self._timer.cancel()
        self.server.stop()

    def on_subscribe(self, topic: str) -> None:
        """A client subscribed: a latched topic's last message and the scene are sent again
        (to every subscriber; the SDK has no per-client send), or the newcomer would wait
        for the next change, which never comes while the simulator is paused."""
        self.subscribed.set()
        try:
            self._last_scene = None
            data = self._latest.get(topic)
            channel = self.channels.get(topic)
            if data is not None and channel is not None and topic in self._latched:
                channel.log(data, log_time=self._now_ns())
        except Exception as e:  # never out of an SDK callback
            self.log.warn(f"on subscribe to {topic[:80]}: {type(e).__name__}: {e}")

    def _forward(self, topic: str, f: channels.Forwarded) -> None:
        try:
            msg_type = message_class(f.type_name)
            definition = message_definition(f.type_name)
        except (ImportError, AttributeError, MessageDefinitionError):
            self.log.info(f"not forwarding {topic}: {f.type_name} is not installed")
            return
        channel = Channel(topic, schema=Schema(name=f.type_name, encoding="ros2msg",
                                               data=definition.encode()),
                          message_encoding="cdr", context=self.ctx)
        self.channels[topic] = channel
        keep = topic in self.topics.values() or f.latched

        def on_message(data: bytes) -> None:
            if keep:
                self._latest[topic] = data
                if topic == self.topics["model"]:
                    self._on_model(data)
            if channel.has_sinks():
                channel.log(data, log_time=self._now_ns())

        if f.latched:
            self._latched.add(topic)
        self.node.create_subscription(msg_type, topic, on_message,
                                      LATCHED if f.latched else VIEW, raw=True)

    def _now_ns(self) -> int:
        """Simulation time once /clock is heard (sim, lockstep, replays), else wall time."""
        clock = self._clock_ns
        return clock if clock is not None else time.time_ns()

    def _on_clock(self, msg: Clock) -> None:
        self._clock_ns = timebase.stamp_ns(msg.clock)

    def _on_model(self, data: bytes) -> None:
        try:
            model = dialect.parse_model(deserialize_message(data, String).data)
            self._scene.set_model(params_from_dict(dialect.model_params(model)))
        except (dialect.DialectError, ModelError, ValueError, TypeError) as e:
            self.log.warn(f"state/model not drawn: {str(e)[:160]}", throttle_duration_sec=5.0)
            self._scene.set_model(None)
        self._last_scene = None

    def _tick(self) -> None:
        """Time to the clients; the scene when due and new; the parameter prefetch."""
        now = self._now_ns()
        if self._clock_ns is not None or time.monotonic() > self._wall_time_after:
            self.server.broadcast_time(now)  # not wall time first, then back to sim time
        if not self._have_values.is_set():
            self._prefetch()
        if not self._scene_period_ns:
            return
        wall = time.monotonic_ns()
        if wall < self._next_scene:
            return
        self._next_scene = wall + self._scene_period_ns
        latest = tuple(self._latest.get(self.topics[k], b"")
                       for k in ("legs", "segments", "regime"))
        if not latest[0] or not (self.scene_channel.has_sinks()
                                 or self.transforms_channel.has_sinks()):
            return
        key = (now, *latest)
        if key == self._last_scene:
            return  # paused: nothing new to draw
        self._last_scene = key  # type: ignore[assignment]
        try:
            legs = deserialize_message(latest[0], JointState)
            tension = deserialize_message(latest[1], JointState).effort if latest[1] else []
            regime = deserialize_message(latest[2], String).data if latest[2] else ""
        except Exception as e:  # bytes of another publisher on our topic: skip, say it
            self.log.warn(f"state not drawn: {type(e).__name__}", throttle_duration_sec=5.0)
            return
        view = self._scene.view(timebase.stamp_ns(legs.header.stamp), legs.header.frame_id,
                                list(legs.position), regime, list(tension))
        if view is not None:
            self.scene_channel.log(self._scene.scene(view), log_time=now)
            self.transforms_channel.log(self._scene.follow(view), log_time=now)

    # -- parameters ----------------------------------------------------------------------------

    def _prefetch(self) -> None:
        """Ask the simulator for its parameters once it is there (never blocks)."""
        now = time.monotonic()
        if now < self._fetching or not self.param_client.services_are_ready():
            return
        self._fetching = now + self.call_timeout  # an unanswered request is asked again
        future = self.param_client.get_parameters(self.params.table.names())

        def done(f: Future) -> None:
            self._fetching = 0.0
            try:
                result = f.result()
            except Exception:  # the simulator went away mid-call: try again next tick
                return
            if result is None:
                return
            with self._lock:
                for name, value in zip(self.params.table.names(), result.values):
                    self._values[name] = parameter_value_to_python(value)
            self._have_values.set()

        future.add_done_callback(done)

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        if event.node != self.sim:
            return
        changed = []
        with self._lock:
            for p in (*event.new_parameters, *event.changed_parameters):
                if p.name in self.params.table:
                    self._values[p.name] = parameter_value_to_python(p.value)
                    changed.append(p.name)
        out = self._foxglove_values(changed)
        if out:
            self.server.publish_parameter_values(out)

    def _foxglove_values(self, names: Sequence[str]) -> list[foxglove.Parameter]:
        out = []
        with self._lock:
            values = dict(self._values)
        for name in names:
            if name not in values:
                continue
            try:
                out.append(to_foxglove(self.params.name(name), self.params.table[name],
                                       values[name]))
            except (TypeError, ValueError):
                continue  # a value of another type than the table's: not shown
        return out

    def get_parameters(self, names: Sequence[object]) -> list[foxglove.Parameter]:
        """The current values of the named parameters (all for none), as the simulator has
        them; empty while the simulator has not answered (say so to the client)."""
        try:
            wanted = self.params.wanted(names)
        except ConfigError as e:
            self._refuse(str(e))
            return []
        if not self._have_values.wait(self.call_timeout):
            self._refuse(f"{self.sim}: its parameters are not available (is it running?)")
            return []
        return self._foxglove_values([p.name for p in wanted])

    def set_parameters(self, parameters: Sequence[foxglove.Parameter]
                       ) -> list[foxglove.Parameter]:
        """Set parameters on the simulator; every rejection goes back with its reason. The
        answer holds every named parameter at its value after the request."""
        try:
            return self._set_parameters(parameters)
        except Exception as e:  # never out of an SDK callback
            self._refuse(f"parameter request failed: {type(e).__name__}: {str(e)[:160]}")
            return []

    def _set_parameters(self, parameters: Sequence[foxglove.Parameter]
                        ) -> list[foxglove.Parameter]:
        if len(parameters) > MAX_REQUEST:
            self._refuse(f"more than {MAX_REQUEST} parameters in one request")
            return []
        reasons: list[str] = []
        accepted: list[tuple[str, object]] = []
        for p in parameters:
            try:
                param, value = self.params.check(p.name, p.get_value())
            except ConfigError as e:
                reasons.append(str(e))
                continue
            accepted.append((param.name, value))
        if accepted:
            ros = [Parameter(name, _ROS_TYPE[self.params.table[name].kind], value)
                   for name, value in accepted]
            result = self._wait(self.param_client.set_parameters(ros))
            if result is None:
                reasons.append(f"{self.sim}: no answer within {self.call_timeout:g} s")
            else:
                for (name, value), r in zip(accepted, result.results):
                    if r.successful:
                        with self._lock:
                            self._values[name] = value
                    else:
                        reasons.append(r.reason or f"parameter '{name}': refused by {self.sim}")
        for reason in reasons[:MAX_REASONS]:
            self._refuse(reason)
        if len(reasons) > MAX_REASONS:
            self._refuse(f"... and {len(reasons) - MAX_REASONS} more rejections")
        named = [p for p in (self.params.param(q.name) for q in parameters) if p is not None]
        return self._foxglove_values(list(dict.fromkeys(p.name for p in named)))

    def _refuse(self, reason: str) -> None:
        """One line to the log and to the clients (a Foxglove status message)."""
        self.log.warn(f"refused: {reason}")
        self.server.publish_status(reason, StatusLevel.Error)

    def _wait(self, future: Future) -> Any:
        """The future's result, or None after ``call_timeout`` (bounded; SDK threads only)."""
        done = threading.Event()
        future.add_done_callback(lambda _f: done.set())
        if not (future.done() or done.wait(self.call_timeout)):
            future.cancel()
            return None
        try:
            return future.result()
        except Exception:
            return None

    # -- services ------------------------------------------------------------------------------

    def _service(self, name: str, kind: ServiceKind) -> Service:
        def schema(title: str, body: dict[str, object]) -> MessageSchema:
            return MessageSchema(encoding="json", schema=Schema(
                name=title, encoding="jsonschema", data=json.dumps(body).encode()))

        return Service(
            name=f"{self.sim}/{name}",
            schema=ServiceSchema(name=kind.type_name,
                                 request=schema(f"{kind.type_name}_Request",
                                                kind.request_schema),
                                 response=schema(f"{kind.type_name}_Response",
                                                 kind.response_schema)),
            handler=lambda request: self.call_service(name, kind, request))

    def call_service(self, name: str, kind: ServiceKind, request: ServiceRequest) -> bytes:
        """Forward one Foxglove service call to the simulator (SDK thread). Raises
        ServiceCallError: the SDK sends its one-line text to the client as the call's failure."""
        try:
            fields = parse_request(kind, request.encoding, bytes(request.payload))
        except RequestError as e:
            raise ServiceCallError(f"{self.sim}/{name}: {e}") from None
        client = self.service_clients[name]
        if not client.service_is_ready():
            raise ServiceCallError(f"{self.sim}/{name}: not available (is the simulator running?)")
        req = client.srv_type.Request()
        for field, value in fields.items():
            setattr(req, field, value)
        res = self._wait(client.call_async(req))
        if res is None:
            raise ServiceCallError(f"{self.sim}/{name}: no answer within {self.call_timeout:g} s")
        return response_payload(res.success, res.message)


class ServiceCallError(Exception):
    """A service call that failed; its text is what the Foxglove client sees."""


class CrawlerFoxgloveNode(Node):
    """The ``crawler_foxglove`` node: its parameters (FOXGLOVE table), one LiveBridge."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("crawler_foxglove", **kwargs)  # type: ignore[arg-type]
        values = declare(self, FOXGLOVE)
        self.bridge: LiveBridge | None = None
        self.bridge = LiveBridge(self, **values)  # type: ignore[arg-type]
        self.get_logger().info(
            f"serving {self.bridge.namespace} (simulator {self.bridge.sim}) on "
            f"{self.bridge.url}: in Foxglove, Open connection -> Foxglove WebSocket -> "
            f"{self.bridge.url}")

    def close(self) -> None:
        """Stop the WebSocket server (runner.destroy calls this)."""
        if self.bridge is not None:
            self.bridge.close()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``crawler_foxglove``."""
    return run_node(CrawlerFoxgloveNode, args, table=FOXGLOVE)


if __name__ == "__main__":
    raise SystemExit(main())
