"""``crawler_foxglove`` over a real WebSocket: simulator and bridge in their own processes,
an independent Foxglove client here (``websockets``, written from the protocol specification,
github.com/foxglove/ws-protocol docs/spec.md), and an rclpy subscriber as the reference.

The client decodes what the bridge sends with readers of its own choosing: ``mcap_ros2``
for the ROS 2 messages (cdr + ros2msg schema), ``protobuf`` for the scene (the advertised
FileDescriptorSet). Every wait is bounded.
"""

from __future__ import annotations

import base64
import json
import socket
import struct
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("foxglove")
pytest.importorskip("websockets")

from mcap.records import Schema  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from readers import LEGACY, SUBPROTOCOL, FoxgloveClient  # noqa: E402
from ros_helpers import BIN, fatal_line, free_port, hide_package, require_built, wait_until  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from websockets.exceptions import ConnectionClosed, InvalidStatus  # noqa: E402
from websockets.sync.client import connect  # noqa: E402

from crawler_ros.timebase import stamp_ns  # noqa: E402

# -- helpers -----------------------------------------------------------------------------------

PERIOD_NS = 50_000_000  # rate 20 Hz
#: K for k = L = 1, F+ = 1, F- = 1.5 (MODEL.md's inequalities, solved by hand), in (T1, T2)
HEXAGON = {(-1.5, -1.0), (-1.5, -0.5), (0.5, -1.0), (1.0, -0.5), (1.0, 1.5), (0.5, 1.5)}
FORCE_SCALE, POLYGON_Y = 1.5, -1.5  # the scene draws K in units of max(F+, F-), below the body


def listening_on(port: int) -> set[str]:
    """The local IPv4/IPv6 addresses a socket LISTENs on at ``port`` (from /proc/net)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, port_hex = local.split(":")
            if state == "0A" and int(port_hex, 16) == port:
                if len(address) == 8:
                    found.add(socket.inet_ntop(socket.AF_INET, bytes.fromhex(address)[::-1]))
                else:
                    raw = b"".join(bytes.fromhex(address[i:i + 8])[::-1] for i in range(0, 32, 8))
                    found.add(socket.inet_ntop(socket.AF_INET6, raw))
    return found


def start_bridge(launch: Callable[..., Any], *params: str, ns: str = "",
                 name: str = "crawler_foxglove") -> Any:
    """``crawler_foxglove --ros-args [-r __ns:=NS] -p ...`` (by module while the console
    script is not installed)."""
    args = ["--ros-args", *(["-r", f"__ns:={ns}"] if ns else []),
            *[x for p in params for x in ("-p", p)]]
    if (BIN / "crawler_foxglove").exists():
        return launch("crawler_foxglove", *args, name=name)
    return launch("python", "-m", "crawler_ros.nodes.foxglove_node", *args, name=name)


def ros_decoder(channel: dict[str, Any]) -> Callable[[bytes], Any]:
    """mcap_ros2's decoder for a cdr channel, from its advertised ros2msg schema."""
    assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
    schema = Schema(id=1, name=channel["schemaName"], encoding="ros2msg",
                    data=channel["schema"].encode())
    decoder = DecoderFactory().decoder_for("cdr", schema)
    assert decoder is not None
    return decoder


def protobuf_class(channel: dict[str, Any]) -> Any:
    """The protobuf message class of a channel, from its advertised FileDescriptorSet."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf"
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


def settled(box: list[Any], quiet: float = 0.4, timeout: float = 10.0) -> bool:
    """True once ``box`` has not grown for ``quiet`` seconds (bounded by ``timeout``)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        n = len(box)
        if not wait_until(lambda n=n: len(box) != n, quiet):
            return True
    return False


def values_of(fox: FoxgloveClient, request_id: str) -> dict[str, Any] | None:
    """name -> value of the parameterValues answering ``request_id`` (None before it)."""
    for m in fox.ops("parameterValues"):
        if m.get("id") == request_id:
            return {p["name"]: p["value"] for p in m["parameters"]}
    return None


def statuses(fox: FoxgloveClient) -> list[str]:
    """The messages of every error status so far."""
    return [m["message"] for m in fox.ops("status") if m.get("level") == 2]


# -- the v1 specification (github.com/foxglove/ws-protocol docs/spec.md, foxglove.websocket.v1),
# written down here, not derived from the code: the fields a legacy client reads ------------


def _object(value: Any, required: dict[str, Any], optional: dict[str, Any]) -> list[str]:
    """What is wrong with ``value`` as a JSON object of those fields and types."""
    if not isinstance(value, dict):
        return [f"not an object: {value!r:.80}"]
    wrong = [f"{k} missing or not {t}" for k, t in required.items()
             if not isinstance(value.get(k), t)]
    wrong += [f"{k} not {t}" for k, t in optional.items() if k in value
              and not isinstance(value[k], t)]
    return wrong


_SCHEMA = {"encoding": str, "schemaName": str, "schemaEncoding": str, "schema": str}


def v1_problems(m: dict[str, Any]) -> list[str]:
    """Why a server message is not one of the v1 specification (empty: it is)."""
    op = m.get("op")
    if op == "serverInfo":
        wrong = _object(m, {"name": str, "capabilities": list},
                        {"supportedEncodings": list, "metadata": dict, "sessionId": str})
        return wrong + [f"capability {c!r}" for c in m.get("capabilities", [])
                        if not isinstance(c, str)]
    if op == "advertise":
        return [w for c in m.get("channels", [None]) for w in _object(
            c, {"id": int, "topic": str, "encoding": str, "schemaName": str, "schema": str},
            {"schemaEncoding": str})]
    if op == "advertiseServices":
        wrong = []
        for svc in m.get("services", [None]):
            wrong += _object(svc, {"id": int, "name": str, "type": str}, {})
            for part in ("request", "response"):
                if part in svc:
                    wrong += _object(svc[part], _SCHEMA, {})
                elif not isinstance(svc.get(f"{part}Schema"), str):
                    wrong.append(f"{part} and {part}Schema missing")
        return wrong
    if op == "parameterValues":
        wrong = _object(m, {"parameters": list}, {"id": str})
        for p in m.get("parameters", []):
            wrong += _object(p, {"name": str}, {})
            if p.get("type") not in (None, "byte_array", "float64", "float64_array"):
                wrong.append(f"parameter type {p.get('type')!r}")
        return wrong
    if op == "status":
        return _object(m, {"level": int, "message": str}, {"id": str}) + (
            [] if m.get("level") in (0, 1, 2) else ["level"])
    if op == "serviceCallFailure":
        return _object(m, {"serviceId": int, "callId": int, "message": str}, {})
    if op in ("unadvertise", "unadvertiseServices", "removeStatus"):
        key = {"unadvertise": "channelIds", "unadvertiseServices": "serviceIds",
               "removeStatus": "statusIds"}[op]
        return _object(m, {key: list}, {})
    return [f"op {op!r} is not in the v1 specification"]


# -- the test ----------------------------------------------------------------------------------

STATE = ["/state/legs", "/state/segments", "/state/centroid", "/state/regime",
         "/state/events", "/state/model", "/actuation/eps_rate", "/diagnostics",
         "/crawler_sim/rejected"]
SCENE = ["/live/scene", "/live/transforms"]


def test_live_view_over_websocket(client, launch) -> None:
    legs = client.subscribe(JointState, "state/legs")
    segs = client.subscribe(JointState, "state/segments")
    regimes = client.subscribe(String, "state/regime")
    models = client.subscribe(String, "state/model")
    clocks = client.subscribe(Clock, "/clock")
    pub = client.publisher(Float64MultiArray, "actuation/eps_rate")
    sim = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=sim", "-p", "rate:=20.0",
                 "-p", "command_timeout:=0.0")
    port = free_port()
    bridge = start_bridge(launch, f"port:={port}")
    assert wait_until(lambda: len(legs) > 2, 30.0), sim.output
    assert wait_until(lambda: pub.get_subscription_count() > 0, 10.0)
    pub.publish(Float64MultiArray(data=[0.0, -2.0]))  # the crawler moves: eps, T, regime
    fox = FoxgloveClient(f"ws://127.0.0.1:{port}")
    try:
        _check_live_view(fox, bridge, client, legs, segs, regimes, models, clocks, port)
    finally:
        fox.close()
    assert bridge.alive(), bridge.output
    assert "Traceback" not in bridge.output, bridge.output
    # what clients sent is quoted in the log, if at all, on short lines
    assert max(len(line) for line in bridge.output.splitlines()) < 600


def _check_live_view(fox, bridge, client, legs, segs, regimes, models, clocks, port) -> None:
    # the server: what it can do, where it listens, its channels and services
    info = fox.wait(lambda: fox.ops("serverInfo"))
    assert info, bridge.output
    assert {"parameters", "services", "time"} <= set(info[0]["capabilities"])
    assert "json" in info[0]["supportedEncodings"]
    assert listening_on(port) == {"127.0.0.1"}

    def advertised() -> dict[str, dict[str, Any]]:
        return {c["topic"]: c for m in fox.ops("advertise") for c in m["channels"]}

    assert fox.wait(lambda: set(STATE + SCENE) <= set(advertised())), advertised().keys()
    channels = advertised()
    assert channels["/state/legs"]["schemaName"] == "sensor_msgs/msg/JointState"
    assert channels["/state/model"]["schemaName"] == "std_msgs/msg/String"
    assert channels["/live/scene"]["schemaName"] == "foxglove.SceneUpdate"
    assert channels["/live/transforms"]["schemaName"] == "foxglove.FrameTransforms"
    services = fox.wait(lambda: {s["name"]: s for m in fox.ops("advertiseServices")
                                 for s in m["services"]})
    assert {"/crawler_sim/reset", "/crawler_sim/pause", "/crawler_sim/step"} <= set(services)

    # subscribe; what arrives decodes to what the simulator publishes, exactly
    topics = ["/state/legs", "/state/segments", "/state/regime", "/live/scene",
              "/live/transforms", "/state/model"]
    fox.send({"op": "subscribe", "subscriptions": [
        {"id": i, "channelId": channels[t]["id"]} for i, t in enumerate(topics)]})
    decode_legs = ros_decoder(channels["/state/legs"])
    decode_regime = ros_decoder(channels["/state/regime"])
    scene_class = protobuf_class(channels["/live/scene"])

    def matched(sub: int, box: list[Any]) -> list[tuple[Any, Any]]:
        ref = {stamp_ns(m.header.stamp): m for m in list(box)}
        pairs = [(d, ref.get(stamp_ns(d.header.stamp)))
                 for d in (decode_legs(p) for _t, p in list(fox.data.get(sub, [])))]
        return [(d, r) for d, r in pairs if r is not None]

    assert fox.wait(lambda: len(matched(0, legs)) >= 5 and len(matched(1, segs)) >= 5
                    and len(fox.data.get(3, [])) >= 2), bridge.output
    for sub, box in ((0, legs), (1, segs)):
        pairs = matched(sub, box)
        for d, r in pairs:
            assert list(d.position) == list(r.position)
            assert list(d.velocity) == list(r.velocity)
            assert list(d.effort) == list(r.effort)
            assert list(d.name) == list(r.name)
    eps = [list(d.position) for d, _r in matched(1, segs)]
    assert eps[0] != eps[-1]  # the crawler moved while we watched
    texts = {m.data for m in list(regimes)}
    assert fox.wait(lambda: fox.data.get(2))
    assert all(decode_regime(p).data in texts for _t, p in list(fox.data[2]))

    # the latched model reaches a client that subscribed after it was published
    assert fox.wait(lambda: fox.data.get(5)), bridge.output
    model = json.loads(ros_decoder(channels["/state/model"])(fox.data[5][-1][1]).data)
    assert (model["rate"], model["clock_mode"], model["stiffness"]) == (20.0, "sim", [1.0, 1.0])

    # the scene: legs where the simulator has them, K and the tension for N = 2
    scene = scene_class.FromString(fox.data[3][-1][1])
    body = next(e for e in scene.entities if e.id == "crawler/body")
    stamp = body.timestamp.seconds * 1_000_000_000 + body.timestamp.nanos
    ref = next(m for m in list(legs) if stamp_ns(m.header.stamp) == stamp)
    assert [s.pose.position.x for s in body.spheres] == list(ref.position)
    assert body.frame_id == ref.header.frame_id
    stasis = next(e for e in scene.entities if e.id == "crawler/stasis")
    corners = {(round(p.x * FORCE_SCALE, 12), round((p.y - POLYGON_Y) * FORCE_SCALE, 12))
               for p in stasis.lines[0].points}
    assert corners == HEXAGON
    dot = stasis.spheres[0].pose.position
    tension = (dot.x * FORCE_SCALE, (dot.y - POLYGON_Y) * FORCE_SCALE)
    assert any(abs(tension[0] - m.effort[0]) < 1e-12 and abs(tension[1] - m.effort[1]) < 1e-12
               for m in list(segs))

    # the time: /clock, exactly
    clock_ns = {stamp_ns(m.clock) for m in list(clocks)}
    assert fox.wait(lambda: len(fox.times) >= 5)
    assert wait_until(lambda: set(fox.times[-5:]) <= {stamp_ns(m.clock) for m in list(clocks)},
                      5.0), (fox.times[-5:], sorted(clock_ns)[-5:])
    assert fox.times[-5:] == sorted(fox.times[-5:])

    # services: pause, step (one tick, exactly one period later), resume
    def call(name: str, call_id: int, payload: bytes) -> dict[str, Any]:
        fox.call(services[name]["id"], call_id, payload)
        got = fox.wait(lambda: fox.responses.get(call_id) or [
            m for m in fox.ops("serviceCallFailure") if m["callId"] == call_id])
        assert got, f"no answer to {name}"
        assert not isinstance(got, list), got[0]["message"]
        assert got[1] == "json"
        return json.loads(got[2])

    assert call("/crawler_sim/pause", 1, b'{"data": true}')["success"] is True
    assert settled(legs)
    count, last = len(legs), stamp_ns(legs[-1].header.stamp)
    assert call("/crawler_sim/step", 2, b"{}")["success"] is True
    assert wait_until(lambda: len(legs) == count + 1, 10.0)
    assert stamp_ns(legs[-1].header.stamp) == last + PERIOD_NS
    assert settled(legs) and len(legs) == count + 1

    # parameters: read them all, set one and see it take effect in the simulator
    fox.send({"op": "getParameters", "parameterNames": [], "id": "all"})
    every = fox.wait(lambda: values_of(fox, "all"))
    assert every, statuses(fox)
    assert every["/crawler_sim.rate"] == 20.0 and every["/crawler_sim.clock_mode"] == "sim"
    assert every["/crawler_sim.friction_backward"] == [1.5]
    fox.send({"op": "setParameters", "id": "set", "parameters": [
        {"name": "/crawler_sim.rate", "value": 40, "type": "float64"}]})
    assert fox.wait(lambda: values_of(fox, "set")) == {"/crawler_sim.rate": 40.0}, \
        (statuses(fox), bridge.output)
    assert wait_until(lambda: any(json.loads(m.data)["rate"] == 40.0 for m in list(models)),
                      10.0)
    from rcl_interfaces.srv import GetParameters

    got = client.call(GetParameters, "/crawler_sim/get_parameters",
                      GetParameters.Request(names=["rate"]))
    assert got.values[0].double_value == 40.0
    last = stamp_ns(legs[-1].header.stamp)
    assert call("/crawler_sim/step", 7, b"{}")["success"] is True  # a tick is now 25 ms
    assert wait_until(lambda: stamp_ns(legs[-1].header.stamp) == last + PERIOD_NS // 2, 10.0)

    fox.send({"op": "setParameters", "id": "array", "parameters": [
        {"name": "/crawler_sim.friction_backward", "value": [1.7], "type": "float64_array"}]})
    assert fox.wait(lambda: values_of(fox, "array")) == {
        "/crawler_sim.friction_backward": [1.7]}, (statuses(fox), bridge.output)
    # (one F- for all legs, or one per leg: the model may write it either way)
    assert wait_until(lambda: any(set(json.loads(m.data)["friction_backward"]) == {1.7}
                                  for m in list(models)), 10.0), [m.data for m in models]
    got = client.call(GetParameters, "/crawler_sim/get_parameters",
                      GetParameters.Request(names=["friction_backward"]))
    assert list(got.values[0].double_array_value) == [1.7]

    # refused: the table's reason (range), the simulator's own reason (cross-parameter)
    fox.send({"op": "setParameters", "id": "bad", "parameters": [
        {"name": "/crawler_sim.rate", "value": -5}]})
    assert fox.wait(lambda: values_of(fox, "bad")) == {"/crawler_sim.rate": 40.0}
    sim_says = client.set_parameters("/crawler_sim", {"rate": -5.0})[0]
    assert not sim_says.successful and sim_says.reason in statuses(fox), statuses(fox)
    want = client.set_parameters("/crawler_sim", {"friction_forward": [1.0, 1.0]})[0]
    assert not want.successful and want.reason
    fox.send({"op": "setParameters", "id": "cross", "parameters": [
        {"name": "/crawler_sim.friction_forward", "value": [1.0, 1.0],
         "type": "float64_array"}]})
    assert fox.wait(lambda: values_of(fox, "cross")) == {"/crawler_sim.friction_forward": [1.0]}
    assert fox.wait(lambda: want.reason in statuses(fox)), (want.reason, statuses(fox))

    # a change made elsewhere (a ROS parameter client) is pushed to subscribed clients
    fox.send({"op": "subscribeParameterUpdates",
              "parameterNames": ["/crawler_sim.max_eps_rate"]})
    fox.send({"op": "getParameters", "parameterNames": ["/crawler_sim.max_eps_rate"],
              "id": "sync"})  # answered after the subscription, in order
    assert fox.wait(lambda: values_of(fox, "sync")) == {"/crawler_sim.max_eps_rate": 100.0}
    assert client.set_parameters("/crawler_sim", {"max_eps_rate": 50.0})[0].successful
    assert fox.wait(lambda: [m for m in fox.ops("parameterValues") if "id" not in m and any(
        p["name"] == "/crawler_sim.max_eps_rate" and p["value"] == 50.0
        for p in m["parameters"])]), fox.ops("parameterValues")[-3:]

    # hostile input: answered with a reason, the bridge stays up and keeps serving
    fox.call(services["/crawler_sim/pause"]["id"], 3, b'{"data": "yes"}')
    fox.call(services["/crawler_sim/pause"]["id"], 4, b"\xff\xfe")
    fox.call(services["/crawler_sim/step"]["id"], 5, b'{"data": true, "x": 1}')
    failures = fox.wait(lambda: {m["callId"]: m["message"] for m in fox.ops("serviceCallFailure")
                                 if m["callId"] in (3, 4, 5)} if len(
        [m for m in fox.ops("serviceCallFailure") if m["callId"] in (3, 4, 5)]) == 3 else None)
    assert failures and "true or false" in failures[3] and "JSON" in failures[4], failures
    fox.send({"op": "setParameters", "id": "junk", "parameters": [
        {"name": "/crawler_sim.nope", "value": 1},
        {"name": "/crawler_sim.max_eps_rate", "value": [1.0] * 20_000, "type": "float64_array"},
        {"name": "/crawler_sim.clock_mode", "value": "wall"}]})
    assert fox.wait(lambda: values_of(fox, "junk")) == {"/crawler_sim.max_eps_rate": 50.0,
                                                        "/crawler_sim.clock_mode": "sim"}
    assert fox.wait(lambda: any("nope" in s for s in statuses(fox))
                    and any("max_eps_rate" in s for s in statuses(fox))
                    and any("clock_mode" in s for s in statuses(fox))), statuses(fox)
    # garbage from a second client (the SDK may drop that connection): the first is served on
    rogue = FoxgloveClient(f"ws://127.0.0.1:{port}")
    try:
        for junk in ("not json", "{}", '{"op": "nope"}', json.dumps({"op": "x" * 100_000}),
                     '{"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 99999}]}',
                     '{"op": "setParameters", "parameters": [{"name": 5, "value": 1}]}',
                     '{"op": "getParameters", "parameterNames": ' + json.dumps(
                         [f"/crawler_sim.x{i}" for i in range(1000)]) + ', "id": "many"}'):
            rogue.ws.send(junk)
        for junk_bytes in (b"", b"\x09", b"\x02\x01", struct.pack("<BIII", 2, 1, 1, 99) + b"js",
                           struct.pack("<BIII", 2, 99999, 1, 4) + b"json{}"):
            rogue.ws.send(junk_bytes)
    except ConnectionClosed:
        pass  # refused by the SDK: fine
    finally:
        rogue.close()
    assert call("/crawler_sim/pause", 6, b'{"data": false}')["success"] is True
    n = len(fox.data[0])
    assert fox.wait(lambda: len(fox.data[0]) > n + 3), "the bridge stopped serving"


def test_namespaced_crawler(client, launch) -> None:
    """Simulator and bridge in /robot1: channels, services and parameters under that name."""
    legs = client.subscribe(JointState, "/robot1/state/legs")
    launch("crawler_sim", "--ros-args", "-r", "__ns:=/robot1", "-p", "clock_mode:=sim",
           "-p", "rate:=20.0")
    port = free_port()
    # no namespace parameter: the crawler's is the bridge's own
    bridge = start_bridge(launch, f"port:={port}", "scene_rate:=0.0", ns="/robot1")
    fox = FoxgloveClient(f"ws://127.0.0.1:{port}")
    try:
        def advertised() -> dict[str, dict[str, Any]]:
            return {c["topic"]: c for m in fox.ops("advertise") for c in m["channels"]}

        assert fox.wait(lambda: {"/robot1/state/legs", "/robot1/live/scene",
                                 "/robot1/crawler_sim/rejected"} <= set(advertised())), \
            bridge.output
        assert "/state/legs" not in advertised()
        services = fox.wait(lambda: {s["name"] for m in fox.ops("advertiseServices")
                                     for s in m["services"]})
        assert {"/robot1/crawler_sim/pause", "/robot1/crawler_sim/step",
                "/robot1/crawler_sim/reset"} == services
        channel = advertised()["/robot1/state/legs"]
        fox.send({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channel["id"]}]})
        decode = ros_decoder(channel)

        def matched() -> list[tuple[Any, Any]]:
            ref = {stamp_ns(m.header.stamp): m for m in list(legs)}
            got = [decode(p) for _t, p in list(fox.data.get(7, []))]
            return [(d, ref[stamp_ns(d.header.stamp)]) for d in got
                    if stamp_ns(d.header.stamp) in ref]

        assert fox.wait(lambda: len(matched()) >= 3), bridge.output
        assert all(list(d.position) == list(r.position) for d, r in matched())
        fox.send({"op": "getParameters", "parameterNames": ["/robot1/crawler_sim.rate",
                                                            "/crawler_sim.rate"], "id": "ns"})
        assert fox.wait(lambda: values_of(fox, "ns")) == {"/robot1/crawler_sim.rate": 20.0}
    finally:
        fox.close()
    assert "Traceback" not in bridge.output, bridge.output


def test_bad_start_is_one_line(launch) -> None:
    """A port that is taken, or a namespace that is none: exit 2 with one line, no trace."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        busy = start_bridge(launch, f"port:={port}", name="busy")
        bad = start_bridge(launch, "port:=0", "namespace:=/1bad", name="bad")
        assert busy.proc.wait(30) == 2 and bad.proc.wait(30) == 2
    for proc, words in ((busy, f"cannot listen on 127.0.0.1:{port}"),
                        (bad, "not a ROS namespace")):
        assert words in fatal_line(proc.output), proc.output


def test_bridge_on_a_node_of_ours(client, launch) -> None:
    """``LiveBridge`` on a node someone else spins (what ``crawler-ros demo --live`` does):
    services and parameters are answered while that executor runs in another thread."""
    from crawler_ros.nodes.foxglove_node import LiveBridge

    legs = client.subscribe(JointState, "state/legs")
    launch("crawler_sim", "--ros-args", "-p", "clock_mode:=sim", "-p", "rate:=20.0")
    bridge = LiveBridge(client.node, port=0, scene_rate=10.0)
    try:
        assert bridge.url == f"ws://127.0.0.1:{bridge.port}" and bridge.port > 0
        assert wait_until(lambda: len(legs) > 2, 30.0)
        fox = FoxgloveClient(bridge.url)
        try:
            services = fox.wait(lambda: {s["name"]: s["id"] for m in fox.ops("advertiseServices")
                                         for s in m["services"]})
            fox.call(services["/crawler_sim/pause"], 1, b'{"data": true}')
            answer = fox.wait(lambda: fox.responses.get(1))
            assert answer and json.loads(answer[2])["success"] is True
            fox.send({"op": "getParameters", "parameterNames": ["/crawler_sim.rate"],
                      "id": "r"})
            assert fox.wait(lambda: values_of(fox, "r")) == {"/crawler_sim.rate": 20.0}
        finally:
            fox.close()
    finally:
        bridge.close()


def _one_generation(fox: FoxgloveClient, offer: tuple[str, ...], legs: list[Any],
                    clocks: list[Any], bridge: Any) -> dict[str, Any]:
    """Everything a client of one generation uses, checked; its serverInfo."""
    assert fox.subprotocol == (SUBPROTOCOL if SUBPROTOCOL in offer else LEGACY), offer
    info = fox.wait(lambda: fox.ops("serverInfo"))
    assert info, bridge.output
    assert {"parameters", "services", "time"} <= set(info[0]["capabilities"])

    def advertised() -> dict[str, dict[str, Any]]:
        return {c["topic"]: c for m in fox.ops("advertise") for c in m["channels"]}

    assert fox.wait(lambda: set(STATE + SCENE) <= set(advertised())), advertised().keys()
    services = fox.wait(lambda: {s["name"]: s["id"] for m in fox.ops("advertiseServices")
                                 for s in m["services"]})
    channel = advertised()["/state/legs"]
    fox.send({"op": "subscribe", "subscriptions": [{"id": 3, "channelId": channel["id"]}]})
    decode = ros_decoder(channel)

    def matched() -> list[tuple[Any, Any]]:
        ref = {stamp_ns(m.header.stamp): m for m in list(legs)}
        got = [decode(p) for _t, p in list(fox.data.get(3, []))]
        return [(d, ref[stamp_ns(d.header.stamp)]) for d in got if stamp_ns(d.header.stamp) in ref]

    assert fox.wait(lambda: len(matched()) >= 3), bridge.output
    assert all(list(d.position) == list(r.position) for d, r in matched())
    assert fox.wait(lambda: len(fox.times) >= 3)
    assert wait_until(lambda: set(fox.times[-3:]) <= {stamp_ns(m.clock) for m in list(clocks)},
                      5.0)
    fox.send({"op": "getParameters", "parameterNames": ["/crawler_sim.rate"], "id": "g"})
    assert fox.wait(lambda: values_of(fox, "g")) == {"/crawler_sim.rate": 20.0}
    fox.send({"op": "setParameters", "id": "bad", "parameters": [
        {"name": "/crawler_sim.rate", "value": -5}]})  # refused: a status message
    assert fox.wait(lambda: values_of(fox, "bad")) == {"/crawler_sim.rate": 20.0}
    assert fox.wait(lambda: statuses(fox))
    fox.call(services["/crawler_sim/pause"], 1, b'{"data": false}')
    answer = fox.wait(lambda: fox.responses.get(1))
    assert answer and answer[1] == "json" and json.loads(answer[2])["success"] is True
    fox.call(services["/crawler_sim/pause"], 2, b'{"data": 1}')
    assert fox.wait(lambda: [m for m in fox.ops("serviceCallFailure") if m["callId"] == 2])
    with fox.lock:
        wrong = {m.get("op"): v1_problems(m) for m in fox.json if v1_problems(m)}
    assert not wrong, wrong  # every message the client got is one of the v1 specification
    return {k: v for k, v in info[0].items()}


def test_clients_of_every_generation(client, launch) -> None:
    """foxglove.sdk.v1, the older foxglove.websocket.v1 alone, both (either order): each
    client gets the same server, channels, data, time, parameters and services, in messages
    of the v1 specification; foxglove.sdk.v1.1 passes through; anything else is refused."""
    legs = client.subscribe(JointState, "state/legs")
    clocks = client.subscribe(Clock, "/clock")
    launch("crawler_sim", "--ros-args", "-p", "clock_mode:=sim", "-p", "rate:=20.0")
    port = free_port()
    bridge = start_bridge(launch, f"port:={port}", "scene_rate:=5.0")
    url = f"ws://127.0.0.1:{port}"
    assert wait_until(lambda: len(legs) > 2, 30.0)
    infos = {}
    for offer in ((SUBPROTOCOL,), (LEGACY,), (LEGACY, SUBPROTOCOL), (SUBPROTOCOL, LEGACY)):
        fox = FoxgloveClient(url, subprotocols=offer)
        try:
            infos[offer] = _one_generation(fox, offer, legs, clocks, bridge)
        finally:
            fox.close()
    assert len({json.dumps(i, sort_keys=True) for i in infos.values()}) == 1, infos
    newest = FoxgloveClient(url, subprotocols=("foxglove.sdk.v1.1", SUBPROTOCOL))
    try:
        assert newest.subprotocol == "foxglove.sdk.v1.1"
        assert newest.wait(lambda: [c for m in newest.ops("advertise")
                                    for c in m["channels"] if "schemaId" in c])
    finally:
        newest.close()
    for offer in (["nope"], None):
        with pytest.raises(InvalidStatus) as refused:
            with connect(url, subprotocols=offer, open_timeout=5):
                pass
        assert refused.value.response.status_code == 400
    assert bridge.alive() and "Traceback" not in bridge.output, bridge.output


def serving_playback(url: str, timeout: float = 60.0) -> FoxgloveClient:
    """A client of the bridge once it serves playback control: it restarts its server with
    the bag's range when it hears the replay, closing earlier clients (bounded reconnects)."""
    deadline = time.monotonic() + timeout
    while True:
        fox = FoxgloveClient(url)
        info = fox.wait(lambda fox=fox: fox.ops("serverInfo"), 10.0)
        if info and "playbackControl" in info[0]["capabilities"]:
            return fox
        fox.wait(lambda fox=fox: fox.closed, 10.0)
        fox.close()
        assert time.monotonic() < deadline, "the bridge never served playback control"


def bag_range(bag: Path) -> tuple[int, int]:
    """First and last log time of a bag, from its files' statistics (mcap's own reader)."""
    from mcap.reader import make_reader

    starts, ends = [], []
    for f in bag.glob("*.mcap"):
        with open(f, "rb") as stream:
            stats = make_reader(stream).get_summary().statistics
            starts.append(stats.message_start_time)
            ends.append(stats.message_end_time)
    return min(starts), max(ends)


@pytest.mark.parametrize("controls", ["rosbag2", "fallback"])
def test_bridge_serves_a_replay_with_its_playback_bar(client, launch, tmp_path: Path,
                                                      monkeypatch, controls: str) -> None:
    """A bag played by crawler_replay, seen through the bridge: the recorded states, exactly;
    no simulator behind it (the bridge says so); Foxglove's playback bar over the bag's time
    range: pause, seek and play at another speed (the first messages after the seek are
    stamped from the seek time, /clock follows), the end. Through rosbag2's player services,
    and through the fallback of an install without rosbag2_interfaces (replay and bridge)."""
    import subprocess

    from mcap_ros2.reader import read_ros2_messages

    from crawler_ros.nodes.qos import LATCHED

    if controls == "rosbag2":
        require_built("rosbag2_interfaces")
    else:
        hide_package("rosbag2_interfaces", tmp_path, monkeypatch)
    bag = tmp_path / "bag"
    run = subprocess.run([str(BIN / "crawler-ros"), "demo", "--periods", "1", "--output",
                          str(bag)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    recorded = {}
    for mcap in bag.glob("*.mcap"):
        for m in read_ros2_messages(str(mcap), topics=["/state/legs"]):
            recorded[stamp_ns(m.ros_msg.header.stamp)] = list(m.ros_msg.position)
    assert len(recorded) > 50
    start, end = bag_range(bag)
    progress: list[dict[str, Any]] = []
    client.node.create_subscription(String, "/crawler_replay/progress",
                                    lambda m: progress.append(json.loads(m.data)), LATCHED)
    clocks = client.subscribe(Clock, "/clock")
    replay = launch("crawler_replay", "--ros-args", "-p", f"bag:={bag}", "-p", "hold:=true",
                    "-p", "publish_clock:=true", "-p", "start_paused:=true")
    port = free_port()
    bridge = start_bridge(launch, f"port:={port}", "call_timeout:=2.0")
    fox = serving_playback(f"ws://127.0.0.1:{port}")
    try:
        info = fox.ops("serverInfo")[0]
        assert (info["dataStartTime"], info["dataEndTime"]) == (
            {"sec": start // 10**9, "nsec": start % 10**9},
            {"sec": end // 10**9, "nsec": end % 10**9})
        channel = fox.wait(lambda: {c["topic"]: c for m in fox.ops("advertise")
                                    for c in m["channels"]}.get("/state/legs"))
        fox.send({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channel["id"]}]})
        decode = ros_decoder(channel)

        def state(request_id: str) -> dict[str, Any] | None:
            return next((s for s in fox.states if s["id"] == request_id), None)

        fox.playback(True, 1.0, None, "play")  # the replay started paused
        assert fox.wait(lambda: state("play")), (fox.states, bridge.output)
        assert state("play")["status"] == 0  # playing
        assert fox.wait(lambda: len(fox.data.get(1, [])) >= 10), bridge.output
        for _t, payload in list(fox.data[1]):
            d = decode(payload)
            assert recorded[stamp_ns(d.header.stamp)] == list(d.position)
        assert fox.wait(lambda: len(fox.times) >= 3)
        fox.send({"op": "getParameters", "parameterNames": [], "id": "none"})
        assert fox.wait(lambda: any("not available" in s for s in statuses(fox)))
        fox.call(fox.wait(lambda: {s["name"]: s["id"] for m in fox.ops("advertiseServices")
                                   for s in m["services"]})["/crawler_sim/step"], 1, b"{}")
        failure = fox.wait(lambda: [m["message"] for m in fox.ops("serviceCallFailure")])
        assert failure and "not available" in failure[0]

        # a seek while pausing (whether or not the bag has ended meanwhile): paused there
        middle = start + (end - start) // 2
        fox.playback(False, 1.0, middle, "seek")
        got = fox.wait(lambda: state("seek"))
        assert got and got["did_seek"] and got["time"] == middle and got["status"] == 1, got
        assert wait_until(lambda: progress[-1]["state"] == "paused" and progress[-1][
            "generation"] >= 1 and progress[-1]["time_ns"] == middle, 10.0), progress[-1]
        assert wait_until(lambda: middle in {stamp_ns(c.clock) for c in list(clocks)}, 10.0)
        with fox.lock:
            at = next(i for i, (kind, v) in enumerate(fox.events)
                      if kind == "state" and v["did_seek"])
        fox.playback(True, 2.0, None, "fast")  # play on from there, twice as fast
        got = fox.wait(lambda: state("fast"))
        assert got and got["status"] == 0 and got["speed"] == 2.0, got
        assert wait_until(lambda: progress[-1]["rate"] == 2.0
                          and progress[-1]["played"] > 0, 10.0), progress[-1]
        n = len(fox.events)
        assert fox.wait(lambda: [v for kind, v in fox.events[n:] if kind == "data"])
        with fox.lock:
            after = fox.events[at:]
        first = next(v for kind, v in after if kind == "data")[1]
        assert middle <= first <= middle + 10**9, (first - middle)
        assert all(v >= middle for kind, v in after if kind == "time")

        fox.playback(True, 2.0, end - 10**8, "to the end")
        assert fox.wait(lambda: [s for s in fox.states if s["status"] == 3], 30.0), \
            (fox.states[-3:], progress[-1])  # ended, said by the bridge
        assert wait_until(lambda: progress[-1]["state"] == "ended", 10.0), progress[-1]
        # the bridge drove the replay through the controls its install has
        calls = dict(client.node.get_client_names_and_types_by_node("crawler_foxglove", "/"))
        topics = dict(client.node.get_publisher_names_and_types_by_node("crawler_foxglove",
                                                                        "/"))
        if controls == "rosbag2":
            assert calls["/crawler_replay/seek"] == ["rosbag2_interfaces/srv/Seek"]
            assert calls["/crawler_replay/set_rate"] == ["rosbag2_interfaces/srv/SetRate"]
            assert calls["/crawler_replay/pause"] == ["rosbag2_interfaces/srv/Pause"]
            assert "/crawler_replay/seek" not in topics
            assert "not installed" not in bridge.output + replay.output
        else:
            assert calls["/crawler_replay/pause"] == ["std_srvs/srv/Trigger"]
            assert topics["/crawler_replay/seek"] == ["builtin_interfaces/msg/Time"]
            assert topics["/crawler_replay/set_rate"] == ["std_msgs/msg/Float64"]
            for node in (bridge, replay):
                assert node.output.count("rosbag2_interfaces not installed") == 1, node.output
    finally:
        fox.close()
    assert replay.alive()  # hold: at the end, seekable
    assert bridge.alive() and "Traceback" not in bridge.output, bridge.output
