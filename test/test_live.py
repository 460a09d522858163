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
