"""The ROS-free half of the live view: names, parameter and service mapping, the 3D scene,
the shipped layout. No DDS here (``test_foxglove.py`` runs the bridge for real)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("foxglove")

from crawler_ros.live import channels  # noqa: E402
from crawler_ros.live.layout import layout, layout_text  # noqa: E402
from crawler_ros.live.params import MAX_REQUEST, ParameterMap, to_foxglove  # noqa: E402
from crawler_ros.live.scene import SceneBuilder  # noqa: E402
from crawler_ros.live.services import (  # noqa: E402
    SET_BOOL,
    SIM_SERVICES,
    TRIGGER,
    RequestError,
    parse_request,
)
from crawler_ros.model import CrawlerParams  # noqa: E402
from crawler_ros.parameters import ConfigError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: K for k = L = 1, F+ = 1, F- = 1.5 (MODEL.md's inequalities, solved by hand), in (T1, T2)
HEXAGON = {(-1.5, -1.0), (-1.5, -0.5), (0.5, -1.0), (1.0, -0.5), (1.0, 1.5), (0.5, 1.5)}


def test_namespaces_and_names() -> None:
    assert channels.namespace("", "/") == "/"
    assert channels.namespace("", "/own/ns") == "/own/ns"
    assert channels.namespace("robot1") == "/robot1"
    assert channels.namespace("/a/b_2/") == "/a/b_2"
    for bad in ("/1x", "a//b", "a b", "/" + "x" * 300, "ns/../x", "~"):
        with pytest.raises(ConfigError, match="namespace"):
            channels.namespace(bad)
    assert channels.resolve("/", "state/legs") == "/state/legs"
    assert channels.resolve("/r1", "state/legs") == "/r1/state/legs"
    assert channels.resolve("/r1", "/diagnostics") == "/diagnostics"
    assert channels.node_name("crawler_sim") == "crawler_sim"
    for bad in ("", "a/b", "9sim", "sim node"):
        with pytest.raises(ConfigError, match="sim_node"):
            channels.node_name(bad)
    topics = dict(channels.forwarded_topics("/r1", "sim"))
    assert {"/r1/state/legs", "/r1/state/model", "/r1/sim/rejected", "/diagnostics"} <= \
        set(topics)
    assert topics["/r1/state/model"].latched and not topics["/r1/state/legs"].latched


@pytest.mark.parametrize("host, local", [("127.0.0.1", True), ("127.0.0.2", True),
                                         ("::1", True), ("localhost", True),
                                         ("0.0.0.0", False), ("::", False),
                                         ("192.168.1.10", False), ("example.org", False)])
def test_loopback(host: str, local: bool) -> None:
    assert channels.is_loopback(host) is local


def test_parameter_map_checks_every_value() -> None:
    m = ParameterMap("/r1/crawler_sim")
    assert m.name("rate") == "/r1/crawler_sim.rate"
    assert m.param("/r1/crawler_sim.rate").name == "rate"
    assert m.param("/crawler_sim.rate") is None and m.param(3) is None
    assert m.param("/r1/crawler_sim.nope") is None
    param, value = m.check("/r1/crawler_sim.rate", 100)
    assert param.name == "rate" and value == 100.0 and isinstance(value, float)
    assert m.check("/r1/crawler_sim.stiffness", [1, 2.5])[1] == [1.0, 2.5]
    cases = [("/r1/crawler_sim.nope", 1, "not a parameter of /r1/crawler_sim"),
             ("/r1/crawler_sim.rate", None, "no value"),
             ("/r1/crawler_sim.rate", b"\x00", "expected a double"),
             ("/r1/crawler_sim.rate", {"a": 1}, "expected a double"),
             ("/r1/crawler_sim.rate", -5, "must be >= 0.001, got -5"),
             ("/r1/crawler_sim.rate", "fast", "expected a double"),
             ("/r1/crawler_sim.publish_every", 1.5, "expected an integer"),
             ("/r1/crawler_sim.start_paused", 1, "expected a bool"),
             ("/r1/crawler_sim.stiffness", [1.0] * 10_001, "more than 10000 values"),
             ("/r1/crawler_sim.stiffness", [1.0, float("nan")], "must be finite"),
             ("/r1/crawler_sim.clock_mode", "fast", "must be one of wall, sim, lockstep"),
             ("/r1/crawler_sim.frame_id", "x" * 5000, "longer than 4096")]
    for name, value, reason in cases:
        with pytest.raises(ConfigError) as e:
            m.check(name, value)
        assert reason in str(e.value) and "\n" not in str(e.value)
    assert [p.name for p in m.wanted([])][:2] == ["stiffness", "rest_length"]
    assert [p.name for p in m.wanted(["/r1/crawler_sim.rate", "x", "/r1/crawler_sim.rate"])] \
        == ["rate"]
    with pytest.raises(ConfigError, match=f"more than {MAX_REQUEST}"):
        m.wanted(["x"] * (MAX_REQUEST + 1))


def test_foxglove_values_keep_their_type() -> None:
    from foxglove import ParameterType

    m = ParameterMap("/crawler_sim")
    rate = to_foxglove("/crawler_sim.rate", m.table["rate"], 100.0)
    assert rate.type == ParameterType.Float64 and rate.get_value() == 100.0
    empty = to_foxglove("/crawler_sim.initial_eps", m.table["initial_eps"], None)
    assert empty.type == ParameterType.Float64Array and empty.get_value() == []
    every = to_foxglove("/crawler_sim.publish_every", m.table["publish_every"], 3)
    assert every.get_value() == 3 and isinstance(every.get_value(), int)


def test_service_requests_are_checked() -> None:
    assert parse_request(TRIGGER, "json", b"") == {}
    assert parse_request(TRIGGER, "json", b" {} ") == {}
    assert parse_request(SET_BOOL, "json", b'{"data": true}') == {"data": True}
    bad = [(TRIGGER, "cdr", b"{}", "unsupported encoding"),
           (TRIGGER, "json", b"{" * 5000, "longer than 4096"),
           (TRIGGER, "json", b'{"x": NaN}', "NaN is not allowed"),
           (TRIGGER, "json", b"\xff", "not valid JSON"),
           (TRIGGER, "json", b"[" * 3000 + b"]" * 3000, "longer than"),
           (TRIGGER, "json", b"[]", "expected a JSON object"),
           (TRIGGER, "json", b'{"data": true}', "has no field 'data'"),
           (SET_BOOL, "json", b"{}", "'data' must be true or false"),
           (SET_BOOL, "json", b'{"data": 1}', "'data' must be true or false")]
    for kind, encoding, payload, reason in bad:
        with pytest.raises(RequestError) as e:
            parse_request(kind, encoding, payload)
        assert reason in str(e.value), (payload, str(e.value))
    deep = b"[" * 1000 + b"]" * 1000  # under the size bound, deeper than nothing cares
    with pytest.raises(RequestError):
        parse_request(TRIGGER, "json", deep)
    assert set(SIM_SERVICES) == {"reset", "pause", "step"}


def _decode(message: object) -> object:
    """A foxglove message decoded by protobuf from its own published schema."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    schema = type(message).get_schema()
    files = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    return cls.FromString(message.encode())


def test_scene_of_a_two_segment_crawler() -> None:
    pytest.importorskip("google.protobuf")
    builder = SceneBuilder(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5))
    view = builder.view(1_500_000_000, "world", [0.25, 1.0, 2.5], "+0- faces=leg_1-",
                        [0.3, -0.6])
    scene = _decode(builder.scene(view))
    body = next(e for e in scene.entities if e.id == "crawler/body")
    assert body.frame_id == "world"
    assert (body.timestamp.seconds, body.timestamp.nanos) == (1, 500_000_000)
    assert [s.pose.position.x for s in body.spheres] == [0.25, 1.0, 2.5]
    colours = [(s.color.r, s.color.g, s.color.b) for s in body.spheres]
    assert [tuple(round(c, 6) for c in rgb) for rgb in colours] == \
        [(0.1, 0.4, 1.0), (0.6, 0.6, 0.6), (1.0, 0.2, 0.1)]  # forward, still, backward
    assert [p.x for p in body.lines[0].points] == [0.25, 1.0, 2.5]
    assert body.texts[0].text == "+0- faces=leg_1-"
    assert body.texts[0].pose.position.x == pytest.approx((0.25 + 1.0 + 2.5) / 3)
    stasis = next(e for e in scene.entities if e.id == "crawler/stasis")
    assert stasis.frame_id == "crawler"  # follows the crawler
    corners = {(round(p.x * 1.5, 12), round((p.y + 1.5) * 1.5, 12))
               for p in stasis.lines[0].points}
    assert corners == HEXAGON
    dot = stasis.spheres[0].pose.position
    assert (dot.x * 1.5, (dot.y + 1.5) * 1.5) == pytest.approx((0.3, -0.6), abs=1e-12)
    follow = _decode(builder.follow(view)).transforms[0]
    assert (follow.parent_frame_id, follow.child_frame_id) == ("world", "crawler")
    assert follow.translation.x == pytest.approx(3.75 / 3)


def test_scene_of_other_and_inconsistent_states() -> None:
    pytest.importorskip("google.protobuf")
    three = SceneBuilder(CrawlerParams([1.0] * 3, [1.0] * 3, 1.0, 1.5))
    scene = _decode(three.scene(three.view(0, "", [0, 1, 2, 3], "0000", [0, 0, 0])))
    assert [e.id for e in scene.entities] == ["crawler/body"]  # no polygon for N = 3
    assert scene.entities[0].frame_id == "world"
    two = SceneBuilder(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5))
    assert two.view(0, "w", [1.0], "0", []) is None
    odd = two.view(0, "w", [0, 1, 2], "0+", [1.0])  # short regime code, one tension
    assert odd.code == "000" and odd.tension == ()
    assert [e.id for e in _decode(two.scene(odd)).entities] == ["crawler/body"]
    two.set_model(None)
    assert not two.polygon


def test_layout_shipped_is_the_generated_one() -> None:
    assert (ROOT / "docs" / "foxglove-layout.json").read_text() == layout_text()
    data = layout()
    served = {t for t, _f in channels.forwarded_topics("/", "crawler_sim")}
    served |= {"/live/scene", "/live/transforms", "/markers"}  # markers: a recorded bag's
    config = data["configById"]
    assert set(config["3D!crawler"]["topics"]) <= served
    plotted = [p["value"] for k in ("Plot!legs", "Plot!tensions") for p in config[k]["paths"]]
    assert plotted == ["/state/legs.position[0]", "/state/legs.position[1]",
                       "/state/legs.position[2]", "/state/segments.effort[0]",
                       "/state/segments.effort[1]"]
    assert all(p.split(".")[0] in served for p in plotted)
    assert config["StateTransitions!regime"]["paths"][0]["value"] == "/state/regime.data"
    calls = {v["serviceName"] for k, v in config.items() if k.startswith("CallService!")}
    assert calls == {"/crawler_sim/pause", "/crawler_sim/step", "/crawler_sim/reset"}
    payloads = [json.loads(v["requestPayload"]) for k, v in config.items()
                if k.startswith("CallService!")]
    assert {"data": True} in payloads and {"data": False} in payloads

    def leaves(node: object) -> list[str]:
        if isinstance(node, str):
            return [node]
        return leaves(node["first"]) + leaves(node["second"])  # type: ignore[index]

    assert sorted(leaves(data["layout"])) == sorted(config)
    ns = layout("/robot1")
    assert "/robot1/live/scene" in ns["configById"]["3D!crawler"]["topics"]


def test_console_script_without_starting(monkeypatch, capsys) -> None:
    """``--help`` and a missing foxglove-sdk are answered before ROS or the SDK load."""
    import importlib.util

    from crawler_ros.nodes import launcher

    monkeypatch.setattr("sys.argv", ["crawler_foxglove", "--help"])
    assert launcher.foxglove() == 0
    out = capsys.readouterr().out
    assert "usage: crawler_foxglove" in out and "port (integer, default 8765" in out
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "foxglove" else real(name, *a))
    monkeypatch.setattr("sys.argv", ["crawler_foxglove"])
    assert launcher.foxglove() == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["crawler_foxglove: needs the Foxglove SDK: pip install 'crawler_ros[live]' "
                   "(foxglove-sdk)"]
    monkeypatch.setattr("sys.argv", ["crawler_foxglove", "stray"])
    assert launcher.foxglove() == 2


def test_sdk_log_lines_are_bounded() -> None:
    import logging

    from crawler_ros.live.sdklog import BoundedLines, install

    f = BoundedLines(per_second=3, width=20)

    def record(text: str) -> logging.LogRecord:
        return logging.LogRecord("foxglove.x", logging.ERROR, __file__, 1, text, None, None)

    shown = []
    for i in range(10):
        r = record(f"line {i}\nsecond " + "x" * 50)
        if f.filter(r):
            shown.append(r.getMessage())
    assert shown[0] == "line 0 second xxxxxx... (64 characters)"
    assert len(shown) == 3 and f.dropped == 7
    f.window -= 1.0  # the next second
    r = record("after")
    assert f.filter(r) and r.getMessage() == "(7 lines dropped) after"
    assert install() is install()  # once per process
    assert not logging.getLogger("foxglove").propagate


def test_parameter_cache_and_set_requests() -> None:
    from crawler_ros.live.params import MAX_REASONS, ParameterCache, bounded_reasons, check_set

    now = [0.0]
    m = ParameterMap("/crawler_sim")
    cache = ParameterCache(m, retry_s=3.0, clock=lambda: now[0])
    assert cache.should_ask() and not cache.should_ask()  # one prefetch at a time
    now[0] = 3.5
    assert cache.should_ask()  # unanswered: asked again after retry_s
    cache.unanswered()
    assert cache.should_ask()
    cache.fill({"rate": 100.0, "publish_every": 2, "nope": 1})
    assert cache.ready.is_set() and not cache.should_ask()
    assert [p.get_value() for p in cache.foxglove(["rate", "publish_every", "nope"])] == \
        [100.0, 2]
    assert cache.update({"rate": 50.0, "x": 1}) == ["rate"]
    assert cache.update({"rate": "fast"}) == ["rate"]
    assert cache.foxglove(["rate"]) == []  # a value of another type: not shown
    accepted, reasons = check_set(m, [("/crawler_sim.rate", 10), ("/crawler_sim.nope", 1),
                                      ("/crawler_sim.rate", -1)])
    assert accepted == [("rate", 10.0)] and len(reasons) == 2
    assert "not a parameter of /crawler_sim" in reasons[0] and ">= 0.001" in reasons[1]
    many = bounded_reasons([f"r{i}" for i in range(MAX_REASONS + 5)])
    assert len(many) == MAX_REASONS + 1 and many[-1] == "... and 5 more rejections"


def test_server_time_and_scene_pacing() -> None:
    from crawler_ros.live.timing import ScenePacer, ServerTime

    mono = [0.0]
    t = ServerTime(grace_s=1.0, wall_ns=lambda: 42, monotonic=lambda: mono[0])
    assert t.now_ns() == 42 and not t.broadcastable()  # wall time, not yet
    mono[0] = 1.5
    assert t.broadcastable()
    s = 10**9
    t.heard(50 * s)
    assert t.now_ns() == 50 * s and t.clock_ns == 50 * s
    t.seeked(20 * s)  # a replay jumped back
    t.heard(50 * s + 10)  # a /clock from before the jump, late: ignored
    t.heard(10 * s)
    assert t.now_ns() == 20 * s
    t.heard(20 * s + 10)  # the first from the jump on
    t.heard(50 * s + 20)  # then in order
    assert t.now_ns() == 50 * s + 20
    t.seeked(90 * s)  # forward
    t.heard(50 * s + 30)
    assert t.now_ns() == 90 * s

    ns = [0]
    pacer = ScenePacer(10.0, monotonic_ns=lambda: ns[0])
    assert pacer.enabled and pacer.due() and not pacer.due()
    ns[0] = 100_000_000
    assert pacer.due()
    assert pacer.new((1, b"a")) and not pacer.new((1, b"a"))
    pacer.invalidate()
    assert pacer.new((1, b"a"))
    off = ScenePacer(0.0)
    assert not off.enabled and not off.due()


def test_latest_keeps_what_the_view_needs_again() -> None:
    from crawler_ros.live.forwarding import Latest

    latest = Latest(["/state/legs"])
    latest.keep("/state/model", latched=True)
    assert not latest.offer("/state/events", b"e") and latest.get("/state/events") == b""
    assert latest.offer("/state/legs", b"l") and latest.get("/state/legs") == b"l"
    assert latest.for_newcomer("/state/legs") is None  # not latched
    assert latest.for_newcomer("/state/model") is None  # nothing yet
    latest.offer("/state/model", b"m")
    assert latest.for_newcomer("/state/model") == b"m"


def test_playback_plans_and_states() -> None:
    from foxglove.websocket import PlaybackCommand, PlaybackStatus

    from crawler_ros.bag.player import Progress
    from crawler_ros.live.playback import PlaybackView, plan

    s = 10**9
    p = Progress(bag="b", state="paused", time_ns=5 * s, start_ns=1 * s, end_ns=9 * s,
                 rate=1.0, played=3, generation=0, loop=False)
    got = plan(PlaybackCommand.Play, 2.0, 20 * s, p)
    assert (got.seek_ns, got.rate, got.play, got.refused) == (9 * s, 2.0, True, "")
    same = plan(PlaybackCommand.Pause, 1.0, None, p)
    assert (same.seek_ns, same.rate, same.play) == (None, None, False)
    bad = plan(PlaybackCommand.Play, float("nan"), None, p)
    assert bad.rate is None and "speed not taken" in bad.refused
    view = PlaybackView()
    assert view.state() is None and view.time_range is None
    first = view.update(p)
    assert first.restart and view.time_range == (1 * s, 9 * s)
    view.served = view.time_range
    moved = view.update(Progress(**{**p.__dict__, "generation": 1, "time_ns": 2 * s}))
    assert moved.seeked and not moved.restart and not moved.state
    other = view.update(Progress(**{**p.__dict__, "generation": 1, "end_ns": 8 * s}))
    assert other.restart  # another bag: the server starts again with its range
    state = view.state(did_seek=True, plan=got)
    assert (state.status, state.current_time, state.playback_speed, state.did_seek) == \
        (PlaybackStatus.Playing, 9 * s, 2.0, True)
    ended = view.update(Progress(**{**p.__dict__, "state": "ended", "end_ns": 8 * s,
                                    "generation": 1}))
    assert ended.state and view.state().status == PlaybackStatus.Ended
    assert view.state(plan=same).status == PlaybackStatus.Ended  # a pause does not un-end


@pytest.mark.parametrize("offer, chosen, upstream", [
    (["foxglove.websocket.v1"], "foxglove.websocket.v1", "foxglove.sdk.v1"),
    (["foxglove.sdk.v1"], "foxglove.sdk.v1", "foxglove.sdk.v1"),
    (["foxglove.websocket.v1", "foxglove.sdk.v1"], "foxglove.sdk.v1", "foxglove.sdk.v1"),
    (["foxglove.sdk.v1", "foxglove.sdk.v1.1"], "foxglove.sdk.v1.1", "foxglove.sdk.v1.1"),
    (["foxglove.sdk.v1.10", "foxglove.sdk.v2"], None, None), ([], None, None)])
def test_gate_picks_the_newest_name_offered(offer: list[str], chosen: str | None,
                                            upstream: str | None) -> None:
    from websockets.datastructures import Headers

    from crawler_ros.live import gate

    assert gate.select(offer) == chosen
    assert gate.select(list(reversed(offer))) == chosen  # the client's order does not matter
    if chosen is not None:
        assert gate.upstream(chosen) == upstream
    headers = Headers()
    for name in offer:
        headers["Sec-WebSocket-Protocol"] = f" {name} ,"
    assert gate.offered(headers) == offer


def test_gate_relays_frames_unchanged_and_closes_both_ways() -> None:
    """The front between a websockets client and a websockets echo server of the test's own
    (no SDK, no ROS): text stays text, bytes stay bytes, a close carries its code across."""
    import asyncio
    import threading

    from websockets.asyncio.server import serve
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    from crawler_ros.live.gate import Gate

    seen: list[object] = []
    ready = threading.Event()
    loop = asyncio.new_event_loop()
    box: dict[str, object] = {}

    async def echo(ws: object) -> None:
        seen.append(ws.subprotocol)  # type: ignore[attr-defined]
        async for message in ws:  # type: ignore[attr-defined]
            if message == "close please":
                await ws.close(4001, "asked")  # type: ignore[attr-defined]
                return
            await ws.send(message)  # type: ignore[attr-defined]

    async def run() -> None:
        async with serve(echo, "127.0.0.1", 0, subprotocols=["foxglove.sdk.v1"]) as server:
            box["port"] = server.sockets[0].getsockname()[1]
            box["stop"] = stop = asyncio.Event()
            ready.set()
            await stop.wait()

    thread = threading.Thread(target=lambda: loop.run_until_complete(run()), daemon=True)
    thread.start()
    assert ready.wait(10)
    front = Gate("127.0.0.1", 0, lambda: box["port"])  # type: ignore[arg-type,return-value]
    try:
        with connect(f"ws://127.0.0.1:{front.port}", subprotocols=["foxglove.websocket.v1"],
                     open_timeout=5) as ws:
            assert ws.subprotocol == "foxglove.websocket.v1"
            ws.send("text")
            ws.send(b"\x01\x00bytes")
            assert ws.recv(timeout=5) == "text" and ws.recv(timeout=5) == b"\x01\x00bytes"
            ws.send("close please")
            with pytest.raises(ConnectionClosed) as closed:
                ws.recv(timeout=5)
            assert closed.value.rcvd is not None and closed.value.rcvd.code == 4001
        assert seen == ["foxglove.sdk.v1"]  # what the server behind was offered
    finally:
        front.close()
        loop.call_soon_threadsafe(box["stop"].set)  # type: ignore[attr-defined]
        thread.join(10)
