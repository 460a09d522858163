"""``crawler_foxglove``: a running crawler (or a replay) served to Foxglove, live.

``LiveBridge`` puts together, on any rclpy node (the node's executor delivers the ROS side;
the Foxglove SDK's own threads serve the WebSocket clients), one part per concern, each a
thin ROS side over a ROS-free part of ``crawler_ros.live``:

- forwarding (``Forwarder`` + ``live.forwarding``): every forwarded topic as it is received
  (cdr, ros2msg schema), the latched ones again to a newcomer;
- the scene (``SceneView`` + ``live.scene``, ``live.timing``): the 3D scene at
  ``scene_rate``, drawn only when the state changed;
- the time (``live.timing.ServerTime``): ``/clock`` as the server time;
- the simulator's parameters (``SimParameters`` + ``live.params``): read through its
  parameter services, kept fresh from ``/parameter_events``, set through a parameter client;
- the simulator's services (``SimServices`` + ``live.services``);
- the replay behind it (``ReplayControl`` + ``live.playback``): Foxglove's playback bar;
- the port (``live.gate``): clients of every generation of the protocol.

What a client sends is checked before anything reaches ROS, and every failure goes back to
that client as one line (a status message, or the service call's failure), never as an
exception here.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, Unpack

import foxglove
from builtin_interfaces.msg import Time
from foxglove import Channel, Schema, Service, ServiceRequest
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.websocket import (
    Capability,
    ChannelView,
    Client,
    PlaybackControlRequest,
    PlaybackState,
    ServerListener,
    StatusLevel,
    WebSocketServer,
)
from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import Clock as RclClock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from .. import dialect, timebase
from ..bag.msgdefs import MessageDefinitionError, message_definition
from ..bag.player import PlayerError, Progress
from ..live import channels, sdklog
from ..live.forwarding import Latest
from ..live.gate import Gate
from ..live.params import (
    MAX_REQUEST,
    ParameterCache,
    ParameterMap,
    bounded_reasons,
    check_set,
)
from ..live.playback import PlaybackView, plan
from ..live.scene import SceneBuilder
from ..live.services import (
    SIM_SERVICES,
    ServiceCallError,
    ServiceKind,
    foxglove_service,
    request_fields,
    response_payload,
)
from ..live.timing import ScenePacer, ServerTime
from ..model import ModelError, params_from_dict
from ..parameters import ConfigError, Kind
from ..tables import FOXGLOVE
from . import player_controls
from .message_types import message_class, service_class
from .qos import COMMANDS, LATCHED, PARAMETER_EVENTS, VIEW
from .runner import NodeOptions, declare, run_node

_ROS_TYPE = {Kind.DOUBLE: Parameter.Type.DOUBLE, Kind.INTEGER: Parameter.Type.INTEGER,
             Kind.BOOL: Parameter.Type.BOOL, Kind.STRING: Parameter.Type.STRING,
             Kind.DOUBLE_ARRAY: Parameter.Type.DOUBLE_ARRAY,
             Kind.STRING_ARRAY: Parameter.Type.STRING_ARRAY}
#: Housekeeping (time, parameter prefetch) runs at least this often, in Hz.
MIN_TICK = 5.0
#: The server starts again for another bag's range at most this often (wall seconds): a peer
#: publishing ranges on the replay's topic cannot keep it restarting.
RESTART_MIN_S = 2.0

__all__ = ["CrawlerFoxgloveNode", "LiveBridge", "ServiceCallError", "main"]


def wait_future(future: Future, timeout: float) -> Any:
    """The future's result, or None after ``timeout`` s (bounded; never on the executor that
    completes it: the SDK's threads only)."""
    done = threading.Event()
    future.add_done_callback(lambda _f: done.set())
    if not (future.done() or done.wait(timeout)):
        future.cancel()
        return None
    try:
        return future.result()
    except Exception:  # noqa: BLE001 - the peer went away mid-call: no answer
        return None


class _Listener(ServerListener):
    """The SDK's callbacks, handed to the bridge (which never raises out of them)."""

    def __init__(self, bridge: LiveBridge) -> None:
        self.bridge = bridge

    def on_get_parameters(self, client: Client, param_names: list[str],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        return self.bridge.get_parameters(param_names)

    def on_set_parameters(self, client: Client, parameters: list[foxglove.Parameter],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        return self.bridge.set_parameters(parameters)

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.bridge.on_subscribe(str(channel.topic))

    def on_playback_control_request(self, playback_control_request: PlaybackControlRequest
                                    ) -> PlaybackState | None:
        replay = self.bridge.replay
        return replay.request(playback_control_request) if replay is not None else None


class Forwarder:
    """The forwarded topics: one raw subscription and one Foxglove channel each."""

    def __init__(self, node: Node, ctx: foxglove.Context, ns: str, sim: str, latest: Latest,
                 now_ns: Callable[[], int], on_model: Callable[[bytes], None]) -> None:
        self.node, self.ctx, self.latest, self.now_ns = node, ctx, latest, now_ns
        self.model_topic = channels.resolve(ns, dialect.MODEL)
        self.on_model = on_model
        self.channels: dict[str, Channel] = {}
        for topic, f in channels.forwarded_topics(ns, sim):
            self._forward(topic, f)

    def _forward(self, topic: str, f: channels.Forwarded) -> None:
        try:
            msg_type = message_class(f.type_name)
            definition = message_definition(f.type_name)
        except (ImportError, AttributeError, MessageDefinitionError):
            self.node.get_logger().info(f"not forwarding {topic}: {f.type_name} is not "
                                        "installed")
            return
        channel = Channel(topic, schema=Schema(name=f.type_name, encoding="ros2msg",
                                               data=definition.encode()),
                          message_encoding="cdr", context=self.ctx)
        self.channels[topic] = channel
        if f.latched:
            self.latest.keep(topic, latched=True)

        def on_message(data: bytes) -> None:
            if self.latest.offer(topic, data) and topic == self.model_topic:
                self.on_model(data)
            if channel.has_sinks():
                channel.log(data, log_time=self.now_ns())

        self.node.create_subscription(msg_type, topic, on_message,
                                      LATCHED if f.latched else VIEW, raw=True)

    def resend(self, topic: str) -> None:
        """A latched topic's last message again (to every subscriber: the SDK has no
        per-client send)."""
        data = self.latest.for_newcomer(topic)
        channel = self.channels.get(topic)
        if data is not None and channel is not None:
            channel.log(data, log_time=self.now_ns())


class SceneView:
    """The 3D scene and the followed frame, from the kept state, at the pacer's rate."""

    def __init__(self, node: Node, ctx: foxglove.Context, ns: str, latest: Latest,
                 rate: float) -> None:
        self.log = node.get_logger()
        self.topics = [channels.resolve(ns, t) for t in (dialect.LEGS, dialect.SEGMENTS,
                                                          dialect.REGIME)]
        for t in self.topics:
            latest.keep(t)
        self.latest = latest
        self.builder = SceneBuilder()
        self.pacer = ScenePacer(rate)
        self.scene_channel = SceneUpdateChannel(channels.resolve(ns, channels.SCENE_TOPIC),
                                                context=ctx)
        self.transforms_channel = FrameTransformsChannel(
            channels.resolve(ns, channels.TRANSFORMS_TOPIC), context=ctx)

    def set_model(self, data: bytes) -> None:
        """``state/model`` changed: the stasis domain drawn is the new model's."""
        try:
            model = dialect.parse_model(deserialize_message(data, String).data)
            self.builder.set_model(params_from_dict(dialect.model_params(model)))
        except (dialect.DialectError, ModelError, ValueError, TypeError) as e:
            self.log.warn(f"state/model not drawn: {str(e)[:160]}", throttle_duration_sec=5.0)
            self.builder.set_model(None)
        self.pacer.invalidate()

    def draw(self, now_ns: int) -> None:
        """The scene, if due, watched and new."""
        if not self.pacer.due():
            return
        legs, segs, regime = (self.latest.get(t) for t in self.topics)
        if not legs or not (self.scene_channel.has_sinks()
                            or self.transforms_channel.has_sinks()):
            return
        if not self.pacer.new((now_ns, legs, segs, regime)):
            return  # paused: nothing new to draw
        try:
            state = deserialize_message(legs, JointState)
            tension = deserialize_message(segs, JointState).effort if segs else []
            code = deserialize_message(regime, String).data if regime else ""
        except Exception as e:  # noqa: BLE001 - another publisher's bytes on our topic
            self.log.warn(f"state not drawn: {type(e).__name__}", throttle_duration_sec=5.0)
            return
        view = self.builder.view(timebase.stamp_ns(state.header.stamp), state.header.frame_id,
                                 list(state.position), code, list(tension))
        if view is not None:
            self.scene_channel.log(self.builder.scene(view), log_time=now_ns)
            self.transforms_channel.log(self.builder.follow(view), log_time=now_ns)


class SimParameters:
    """The simulator's parameters: prefetched, kept fresh from its events, set through it."""

    def __init__(self, node: Node, sim: str, call_timeout: float,
                 refuse: Callable[[str], None],
                 publish: Callable[[list[foxglove.Parameter]], None]) -> None:
        self.sim, self.call_timeout = sim, call_timeout
        self.map = ParameterMap(sim)
        self.cache = ParameterCache(self.map, call_timeout)
        self.refuse, self.publish = refuse, publish
        # what the SDK's callbacks use exists before the server starts
        self.client = AsyncParameterClient(node, sim)
        node.create_subscription(ParameterEvent, "/parameter_events", self._on_event,
                                 PARAMETER_EVENTS)

    def prefetch(self) -> None:
        """Ask the simulator for its parameters once it is there (never blocks)."""
        if self.cache.ready.is_set() or not self.client.services_are_ready() or \
                not self.cache.should_ask():
            return
        names = self.map.table.names()

        def done(f: Future) -> None:
            try:
                result = f.result()
            except Exception:  # noqa: BLE001 - the simulator went away: ask again
                self.cache.unanswered()
                return
            if result is None:
                self.cache.unanswered()
                return
            self.cache.fill({n: parameter_value_to_python(v)
                             for n, v in zip(names, result.values)})

        self.client.get_parameters(names).add_done_callback(done)

    def _on_event(self, event: ParameterEvent) -> None:
        if event.node != self.sim:
            return
        changed = self.cache.update({p.name: parameter_value_to_python(p.value)
                                     for p in (*event.new_parameters,
                                               *event.changed_parameters)})
        out = self.cache.foxglove(changed)
        if out:
            self.publish(out)

    def get(self, names: Sequence[object]) -> list[foxglove.Parameter]:
        """The current values of the named parameters (all for none), as the simulator has
        them; empty while it has not answered (said to the client)."""
        try:
            wanted = self.map.wanted(names)
        except ConfigError as e:
            self.refuse(str(e))
            return []
        if not self.cache.ready.wait(self.call_timeout):
            self.refuse(f"{self.sim}: its parameters are not available (is it running?)")
            return []
        return self.cache.foxglove([p.name for p in wanted])

    def set(self, parameters: Sequence[foxglove.Parameter]) -> list[foxglove.Parameter]:
        """Set parameters on the simulator; every rejection goes back with its reason. The
        answer holds every named parameter at its value after the request."""
        if len(parameters) > MAX_REQUEST:
            self.refuse(f"more than {MAX_REQUEST} parameters in one request")
            return []
        accepted, reasons = check_set(self.map, [(p.name, p.get_value()) for p in parameters])
        if accepted:
            ros = [Parameter(name, _ROS_TYPE[self.map.table[name].kind], value)
                   for name, value in accepted]
            result = wait_future(self.client.set_parameters(ros), self.call_timeout)
            if result is None:
                reasons.append(f"{self.sim}: no answer within {self.call_timeout:g} s")
            else:
                for (name, value), r in zip(accepted, result.results):
                    if r.successful:
                        self.cache.update({name: value})
                    else:
                        reasons.append(r.reason or f"parameter '{name}': refused by {self.sim}")
        for reason in bounded_reasons(reasons):
            self.refuse(reason)
        named = [p for p in (self.map.param(q.name) for q in parameters) if p is not None]
        return self.cache.foxglove(list(dict.fromkeys(p.name for p in named)))


class SimServices:
    """The simulator's services, called for Foxglove clients (JSON requests, checked)."""

    def __init__(self, node: Node, sim: str, call_timeout: float) -> None:
        self.sim, self.call_timeout = sim, call_timeout
        self.types = {name: service_class(kind.type_name) for name, kind in SIM_SERVICES.items()}
        self.clients = {name: node.create_client(srv, f"{sim}/{name}")
                        for name, srv in self.types.items()}

    def foxglove_services(self) -> list[Service]:
        """The services as the server advertises them."""
        def handler(name: str, kind: ServiceKind) -> Callable[[ServiceRequest], bytes]:
            return lambda request: self.call(name, kind, request)

        return [foxglove_service(f"{self.sim}/{name}", kind, handler(name, kind))
                for name, kind in SIM_SERVICES.items()]

    def call(self, name: str, kind: ServiceKind, request: ServiceRequest) -> bytes:
        """Forward one Foxglove service call to the simulator (SDK thread). Raises
        ServiceCallError: the SDK sends its one-line text to the client as the call's failure."""
        fields = request_fields(self.sim, name, kind, request.encoding, bytes(request.payload))
        client = self.clients[name]
        if not client.service_is_ready():
            raise ServiceCallError(f"{self.sim}/{name}: not available (is the simulator "
                                   "running?)")
        req = self.types[name].Request()  # (rclpy types client.srv_type as a bare TypeVar)
        for field, value in fields.items():
            setattr(req, field, value)
        res = wait_future(client.call_async(req), self.call_timeout)
        if res is None:
            raise ServiceCallError(f"{self.sim}/{name}: no answer within "
                                   f"{self.call_timeout:g} s")
        return response_payload(res.success, res.message)


class ReplayControl:
    """The replay behind the bridge (``<replay_node>/progress``): its time range for the
    server, its state for the clients, their playback requests turned into its controls:
    rosbag2's player services, or where this install lacks rosbag2_interfaces the replay's
    fallback (``player_controls``, the same rule as the replay's)."""

    def __init__(self, bridge: LiveBridge, replay: str) -> None:
        node = bridge.node
        self.bridge, self.replay, self.log = bridge, replay, node.get_logger()
        self.view = PlaybackView()
        self._heard = threading.Condition()
        self.srv = player_controls.rosbag2_services()
        if self.srv is not None:
            self.pause = node.create_client(self.srv.Pause, f"{replay}/pause")
            self.resume = node.create_client(self.srv.Resume, f"{replay}/resume")
            self.seek = node.create_client(self.srv.Seek, f"{replay}/seek")
            self.set_rate = node.create_client(self.srv.SetRate, f"{replay}/set_rate")
        else:
            self.log.warn(f"{player_controls.PACKAGE} not installed: the replay's seek and "
                          f"speed go to its fallback topics; {player_controls.ENABLE}")
            self.pause = node.create_client(Trigger, f"{replay}/pause")
            self.resume = node.create_client(Trigger, f"{replay}/resume")
            self.seek_pub = node.create_publisher(Time, f"{replay}/seek", COMMANDS)
            self.rate_pub = node.create_publisher(Float64, f"{replay}/set_rate", COMMANDS)
        node.create_subscription(String, f"{replay}/progress", self._on_progress, LATCHED)

    def _on_progress(self, msg: String) -> None:
        try:
            progress = Progress.parse(msg.data)
        except PlayerError as e:
            self.log.warn(f"{self.replay}/progress ignored: {e}", throttle_duration_sec=5.0)
            return
        with self._heard:
            change = self.view.update(progress)
            self._heard.notify_all()
        if change.restart:  # another bag: started again (at most every RESTART_MIN_S)
            self.bridge.serve_soon(self.view.time_range)
            return
        if change.seeked:  # the time jumped: the next messages are stamped from there
            self.bridge.time.seeked(progress.time_ns)
            self.bridge.server.broadcast_time(progress.time_ns)
        elif self.bridge.time.clock_ns is None:  # a replay without publish_clock
            self.bridge.time.heard(progress.time_ns)
        if change.seeked or change.state:
            state = self.view.state(did_seek=change.seeked)
            if state is not None:
                self.bridge.server.broadcast_playback_state(state)

    def request(self, req: PlaybackControlRequest) -> PlaybackState | None:
        """A client's playback request (SDK thread): the replay's controls, in order; the
        state the client is answered with. Never raises."""
        try:
            return self._request(req)
        except Exception as e:  # noqa: BLE001 - never out of an SDK callback
            self.bridge.refuse(f"playback request failed: {type(e).__name__}: {str(e)[:120]}")
            return self.view.state()

    def _request(self, req: PlaybackControlRequest) -> PlaybackState | None:
        progress = self.view.progress
        if progress is None:
            self.bridge.refuse(f"{self.replay}: no replay to control")
            return None
        p = plan(req.playback_command, req.playback_speed, req.seek_time, progress)
        if p.refused:
            self.bridge.refuse(p.refused)
        if not p.play:  # pause first: a seek then leaves it standing exactly there
            self._call(self.pause)
        if p.seek_ns is not None and self._seek(p.seek_ns):
            # the bridge's time jumps when it hears the seek: before anything plays from there
            with self._heard:
                self._heard.wait_for(lambda: self.view.progress is not None and
                                     self.view.progress.generation > progress.generation,
                                     self.bridge.call_timeout)
        if p.rate is not None:
            if self.srv is not None:
                self._call(self.set_rate, self.srv.SetRate.Request(rate=p.rate), "success")
            else:
                self._publish(self.rate_pub, Float64(data=p.rate))
        if p.play:
            self._call(self.resume)
        return self.view.state(did_seek=p.seek_ns is not None, plan=p)

    def _seek(self, ns: int) -> bool:
        if self.srv is not None:
            return self._call(self.seek, self.srv.Seek.Request(time=_time(ns)), "success")
        self._publish(self.seek_pub, _time(ns))
        return True

    def _call(self, client: Any, request: Any = None, answer: str = "") -> bool:
        """Call one of the replay's services (bounded); False, said to the client, if it is
        not there, does not answer, or answers ``answer`` false."""
        if not client.service_is_ready():
            self.bridge.refuse(f"{client.srv_name}: not available (is the replay running?)")
            return False
        res = wait_future(client.call_async(client.srv_type.Request() if request is None
                                            else request), self.bridge.call_timeout)
        if res is None:
            self.bridge.refuse(f"{client.srv_name}: no answer within "
                               f"{self.bridge.call_timeout:g} s")
            return False
        if answer and not getattr(res, answer):
            self.bridge.refuse(f"{client.srv_name}: refused by the replay")
            return False
        return True

    def _publish(self, pub: Any, msg: Any) -> None:
        deadline = time.monotonic() + self.bridge.call_timeout
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        pub.publish(msg)


def _time(ns: int) -> Any:
    sec, nanosec = timebase.split_ns(ns)
    return Time(sec=sec, nanosec=nanosec)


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
                 call_timeout: float = 3.0, replay_node: str = "crawler_replay") -> None:
        self.node = node
        self.log = node.get_logger()
        self.namespace = channels.namespace(namespace, node.get_namespace())
        sim = channels.node_name(sim_node)
        self.sim = channels.resolve(self.namespace, sim)
        self.call_timeout = float(call_timeout)
        #: set once a client has subscribed to a channel (the demo waits for a viewer)
        self.subscribed = threading.Event()
        sdklog.install()
        self.ctx = foxglove.Context()
        self.time = ServerTime()
        self.latest = Latest()
        self._server: WebSocketServer | None = None
        self._serving = threading.Lock()
        self._served_at = 0.0
        self._pending: tuple[tuple[int, int] | None] | None = None
        # what the SDK's callbacks use exists before the server starts; the subscriptions
        # (whose callbacks use the server) come after it
        self.params = SimParameters(node, self.sim, self.call_timeout, self.refuse,
                                    lambda values: self.server.publish_parameter_values(values))
        self.services = SimServices(node, self.sim, self.call_timeout)
        self._listener = _Listener(self)
        self.replay: ReplayControl | None = None
        self.serve(None)
        try:
            self.gate = Gate(host, port, self.backend_port)
        except (OSError, ValueError, RuntimeError) as e:
            self.server.stop()
            raise ConfigError("port", f"cannot listen on {host}:{port}: "
                                      f"{str(e).splitlines()[0][:120]}") from None
        self.host, self.port = host, self.gate.port
        self.scene = SceneView(node, self.ctx, self.namespace, self.latest, scene_rate)
        self.forwarder = Forwarder(node, self.ctx, self.namespace, sim, self.latest,
                                   self.time.now_ns, self.scene.set_model)
        node.create_subscription(Clock, "/clock", self._on_clock, VIEW)
        if replay_node:
            self.replay = ReplayControl(self, channels.resolve(
                self.namespace, channels.node_name(replay_node, "replay_node")))
        tick = max(float(scene_rate), MIN_TICK)
        self._timer = node.create_timer(1.0 / tick, self._tick,
                                        clock=RclClock(clock_type=ClockType.STEADY_TIME))
        if not channels.is_loopback(host):
            self.log.warn(
                f"listening on {host}:{self.port}, beyond this machine: anyone who can reach "
                f"the port sees the run, sets {self.sim}'s parameters and calls its services")

    # -- the server ----------------------------------------------------------------------------

    @property
    def server(self) -> WebSocketServer:
        """The SDK's server now serving (behind the gate)."""
        assert self._server is not None
        return self._server

    def backend_port(self) -> int | None:
        """The port of the SDK's server on 127.0.0.1 (the gate relays to it)."""
        server = self._server
        return server.port if server is not None else None

    def serve(self, time_range: tuple[int, int] | None) -> None:
        """(Re)start the SDK's server, with Foxglove's playback control for ``time_range``
        (a replay's bag). Clients of the previous one are closed and reconnect (the
        channels live in the context and are advertised again)."""
        capabilities = [Capability.Parameters, Capability.Services, Capability.Time]
        if time_range is not None:
            capabilities.append(Capability.PlaybackControl)
        self._served_at = time.monotonic()
        with self._serving:
            old, self._server = self._server, None
            if old is not None:
                old.stop()
            try:
                self._server = foxglove.start_server(
                    name="crawler_foxglove", host="127.0.0.1", port=0,
                    capabilities=capabilities, server_listener=self._listener,
                    supported_encodings=["json"], services=self.services.foxglove_services(),
                    playback_time_range=time_range, context=self.ctx)
            except (RuntimeError, OSError, ValueError) as e:
                raise ConfigError("port", f"cannot start the Foxglove server: "
                                          f"{str(e).splitlines()[0][:120]}") from None
        if self.replay is not None and time_range is not None:
            self.replay.view.served = time_range
            bag = self.replay.view.progress.bag if self.replay.view.progress else ""
            self.log.info(f"a replay is playing {bag!r}: serving "
                          "Foxglove's playback controls for its time range (clients "
                          "reconnect)")

    def serve_soon(self, time_range: tuple[int, int] | None) -> None:
        """``serve(time_range)`` now, or from the timer once RESTART_MIN_S have passed since
        the last start."""
        self._pending = (time_range,)
        if time.monotonic() - self._served_at >= RESTART_MIN_S:
            self._serve_pending()

    def _serve_pending(self) -> None:
        pending, self._pending = self._pending, None
        if pending is not None:
            self.serve(pending[0])

    @property
    def url(self) -> str:
        """The address to open in Foxglove (Open connection -> Foxglove WebSocket)."""
        return f"ws://{self.host}:{self.port}"

    def close(self) -> None:
        """Stop the timer, the gate and the server (the subscriptions go with the node)."""
        self._timer.cancel()
        self.gate.close()
        with self._serving:
            if self._server is not None:
                self._server.stop()

    def refuse(self, reason: str) -> None:
        """One line to the log and to the clients (a Foxglove status message)."""
        self.log.warn(f"refused: {reason}")
        self.server.publish_status(reason, StatusLevel.Error)

    # -- ROS side ------------------------------------------------------------------------------

    def _on_clock(self, msg: Clock) -> None:
        self.time.heard(timebase.stamp_ns(msg.clock))

    def _tick(self) -> None:
        """Time to the clients; the scene when due and new; the parameter prefetch."""
        if self._pending is not None and time.monotonic() - self._served_at >= RESTART_MIN_S:
            self._serve_pending()
        now = self.time.now_ns()
        if self.time.broadcastable():
            self.server.broadcast_time(now)  # not wall time first, then back to sim time
        self.params.prefetch()
        self.scene.draw(now)

    # -- the SDK's callbacks -------------------------------------------------------------------

    def on_subscribe(self, topic: str) -> None:
        """A client subscribed: a latched topic's last message and the scene are sent again,
        or the newcomer would wait for the next change, which never comes while the
        simulator is paused."""
        self.subscribed.set()
        try:
            self.scene.pacer.invalidate()
            self.forwarder.resend(topic)
        except Exception as e:  # noqa: BLE001 - never out of an SDK callback
            self.log.warn(f"on subscribe to {topic[:80]}: {type(e).__name__}: {e}")

    def get_parameters(self, names: Sequence[object]) -> list[foxglove.Parameter]:
        """The simulator's parameters for a client (SDK thread)."""
        return self.params.get(names)

    def set_parameters(self, parameters: Sequence[foxglove.Parameter]
                       ) -> list[foxglove.Parameter]:
        """Set the simulator's parameters for a client (SDK thread); never raises."""
        try:
            return self.params.set(parameters)
        except Exception as e:  # noqa: BLE001 - never out of an SDK callback
            self.refuse(f"parameter request failed: {type(e).__name__}: {str(e)[:160]}")
            return []

    def call_service(self, name: str, kind: ServiceKind, request: ServiceRequest) -> bytes:
        """Forward one Foxglove service call to the simulator (SDK thread)."""
        return self.services.call(name, kind, request)


class CrawlerFoxgloveNode(Node):
    """The ``crawler_foxglove`` node: its parameters (FOXGLOVE table), one LiveBridge."""

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__("crawler_foxglove", **kwargs)
        values = declare(self, FOXGLOVE)
        self.bridge: LiveBridge | None = None
        self.bridge = LiveBridge(
            self, namespace=values.text("namespace"), host=values.text("host"),
            port=values.integer("port"), scene_rate=values.number("scene_rate"),
            sim_node=values.text("sim_node"), call_timeout=values.number("call_timeout"),
            replay_node=values.text("replay_node"))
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
