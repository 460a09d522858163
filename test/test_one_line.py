"""Every error is one bounded line: crawler topics of the wrong type or with forged schemas,
malformed dialect texts and out-of-range numbers in a bag, for every bag tool; and a huge
value through each entry point (node parameter, schedule field, SPEC field, CLI argument,
bag name) gives a short line, not the value whole.

Bags are written with mcap's own writer and rosbags' serializer (not our writer), so that
they can be as foreign as anyone's."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from cli_helpers import MODEL, cli, string_cdr
from mcap.writer import Writer
from readers import TYPESTORE as TS
from ros_helpers import BIN

from crawler_ros import dialect
from crawler_ros.analysis import load_run
from crawler_ros.bag import BagError
from crawler_ros.model import ModelError
from crawler_ros.oneline import MAX_LINE, MAX_QUOTE, cut, line
from crawler_ros.parameters import ConfigError

BIG = "g" * 900_000
#: Longest error line accepted here: a few bounded parts (crawler-ros: error: FILE: FIELD:
#: REASON), each at most MAX_LINE.
LONGEST = 3 * MAX_LINE + 100


def msgdef(type_name: str) -> str:
    return TS.generate_msgdef(type_name, ros_version=2)[0]


def cdr(type_name: str, **fields: object) -> bytes:
    return bytes(TS.serialize_cdr(TS.types[type_name](**fields), type_name))


def joint(stamp_ns: int, values: list[float]) -> bytes:
    import numpy as np

    t = TS.types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    header = TS.types["std_msgs/msg/Header"](stamp=t, frame_id="world")
    a = np.asarray(values, float)
    return cdr("sensor_msgs/msg/JointState", header=header, name=[f"j{i}" for i in
               range(len(values))], position=a, velocity=a * 0, effort=a * 0)


Topic = tuple[str, str, str, list[bytes]]  # topic, type name, schema text, messages


def mcap_bag(path: Path, topics: list[Topic]) -> Path:
    """A bare .mcap file, as any ROS 2 tool could have written it."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        for k, (topic, type_name, schema, messages) in enumerate(topics):
            sid = w.register_schema(type_name, "ros2msg", schema.encode())
            cid = w.register_channel(topic, "cdr", sid)
            for i, data in enumerate(messages):
                t = 1_000_000_000 + i * 10_000_000 + k
                w.add_message(cid, log_time=t, data=data, publish_time=t)
        w.finish()
    return path


def good(ns: str = "", legs: list[bytes] | None = None, segments: list[bytes] | None = None,
         regime: list[bytes] | None = None, events: list[bytes] | None = None,
         model: list[bytes] | None = None) -> list[Topic]:
    """The crawler topics of a two-segment run, each replaceable."""
    js, st = "sensor_msgs/msg/JointState", "std_msgs/msg/String"
    stamps = [1_000_000_000 + i * 10_000_000 for i in range(3)]
    return [
        (f"{ns}/state/legs", js, msgdef(js),
         legs if legs is not None else [joint(s, [0.0, 1.0, 2.0]) for s in stamps]),
        (f"{ns}/state/segments", js, msgdef(js),
         segments if segments is not None else [joint(s, [0.0, 0.0]) for s in stamps]),
        (f"{ns}/state/regime", st, msgdef(st), regime or [string_cdr("000")] * 3),
        (f"{ns}/state/events", st, msgdef(st), events or []),
        (f"{ns}/state/model", st, msgdef(st), model or [string_cdr(json.dumps(MODEL))]),
    ]


def replace(topics: list[Topic], topic: str, new: Topic) -> list[Topic]:
    return [new if t[0] == topic else t for t in topics]


JS, ST = "sensor_msgs/msg/JointState", "std_msgs/msg/String"
HUGE = 10**4000


def forged_joint_state() -> tuple[str, bytes]:
    """A schema named sensor_msgs/msg/JointState whose positions are strings, and one
    message of it (serialized by rosbags from that forged definition)."""
    import numpy as np
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    text = msgdef(JS).replace("float64[] position", "string[] position")
    head = text.split("=" * 80)[0]
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(head, "forged_msgs/msg/JointState"))
    t = store.types["builtin_interfaces/msg/Time"](sec=1, nanosec=0)
    msg = store.types["forged_msgs/msg/JointState"](
        header=store.types["std_msgs/msg/Header"](stamp=t, frame_id=""), name=["a"],
        position=["x"], velocity=np.asarray([1.0]),
        effort=np.asarray([1.0]))
    return text, bytes(store.serialize_cdr(msg, "forged_msgs/msg/JointState"))


FORGED_JS, FORGED_MSG = forged_joint_state()

#: name -> (topics, words of the one line)
BAD_BAGS: dict[str, tuple[list[Topic], list[str]]] = {
    "a String on state/legs": (
        replace(good(), "/state/legs", ("/state/legs", ST, msgdef(ST), [string_cdr("x")] * 3)),
        ["/state/legs", "std_msgs/msg/String", "not sensor_msgs/msg/JointState",
         "wrong type"]),
    "a JointState on state/regime": (
        replace(good(), "/state/regime", ("/state/regime", JS, msgdef(JS),
                                          [joint(1_000_000_000, [1.0])])),
        ["/state/regime", "not std_msgs/msg/String", "wrong type"]),
    "a String schema named JointState": (
        replace(good(), "/state/legs", ("/state/legs", JS, msgdef(ST), [string_cdr("x")] * 3)),
        ["/state/legs", "without the fields of sensor_msgs/msg/JointState"]),
    "positions that are strings": (
        replace(good(), "/state/legs", ("/state/legs", JS, FORGED_JS, [FORGED_MSG])),
        ["/state/legs", "without the fields of sensor_msgs/msg/JointState", "float64"]),
    "a text schema named String without data": (
        replace(good(), "/state/model", ("/state/model", ST, "int32 value\n",
                                         [cdr("std_msgs/msg/Int32", data=3)])),
        ["/state/model", "without the text field"]),
    "an event stamp of 4000 digits": (
        good(events=[string_cdr(f'{{"stamp_ns": {HUGE}, "leg": 1, "from": "0", "to": "+"}}')]),
        ["state/events", "not a time"]),
    "an event of leg 10**30": (
        good(events=[string_cdr('{"stamp_ns": 5, "leg": 1000000000000000000000000000000, '
                            '"from": "0", "to": "+"}')]),
        ["state/events", "leg"]),
    "a model stiffness of 400 digits": (
        good(model=[string_cdr(json.dumps({**MODEL, "stiffness": [10**400, 1.0]}))]),
        ["stiffness[0]", "finite"]),
    "a model of 3 segments, states of 2": (
        good(model=[string_cdr(json.dumps({**MODEL, "stiffness": [1.0] * 3,
                                       "rest_length": [1.0] * 3}))]),
        ["state/segments", "2 segments", "says 3"]),
    "legs that are not segments + 1": (
        good(legs=[joint(1_000_000_000 + i * 10_000_000, [0.0, 1.0]) for i in range(3)]),
        ["state/legs", "2 legs for 2 segments"]),
    "a regime text of ~": (good(regime=[string_cdr("~~~")] * 3), ["state/regime", "+-0"]),
    "a model that is a list": (good(model=[string_cdr("[1, 2]")]), ["state/model", "object"]),
}

COMMANDS = [["resim"], ["export", "--csv", "{out}/csv"], ["plot", "-o", "{out}/fig.png"],
            ["view", "--save", "{out}/run.rrd"]]


def one_line(out: subprocess.CompletedProcess[str], code: int = 2) -> str:
    assert out.returncode == code, (out.returncode, out.stdout[-2000:], out.stderr[-2000:])
    assert "Traceback" not in out.stderr and "internal error" not in out.stderr, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr[-3000:]
    assert len(lines[0]) <= LONGEST, len(lines[0])
    return lines[0]


@pytest.mark.parametrize("case", list(BAD_BAGS))
def test_a_bad_crawler_bag_is_one_line_for_the_reader(tmp_path: Path, case: str) -> None:
    topics, words = BAD_BAGS[case]
    bag = mcap_bag(tmp_path / "run.mcap", topics)
    with pytest.raises((BagError, dialect.DialectError, ModelError)) as e:
        load_run(bag)
    text = str(e.value)
    assert "\n" not in text and len(text) <= MAX_LINE
    for w in words:
        assert w in text, text


@pytest.mark.parametrize("command", COMMANDS, ids=[c[0] for c in COMMANDS])
@pytest.mark.parametrize("case", ["a String on state/legs", "a String schema named JointState",
                                  "an event stamp of 4000 digits",
                                  "a model stiffness of 400 digits"])
def test_every_bag_tool_says_it_in_one_line(tmp_path: Path, command: list[str],
                                            case: str) -> None:
    topics, words = BAD_BAGS[case]
    bag = mcap_bag(tmp_path / "run.mcap", topics)
    args = [a.format(out=tmp_path) for a in command]
    text = one_line(cli(args[0], str(bag), *args[1:]))
    assert text.startswith("crawler-ros: error: "), text
    for w in words:
        assert w in text, text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]  # nothing half-made


def test_the_good_bag_passes_every_tool(tmp_path: Path) -> None:
    """The bags above differ from this one by one topic: it is read by every tool."""
    bag = mcap_bag(tmp_path / "run.mcap", good())
    run = load_run(bag)
    assert len(run.legs) == 3 and len(run.regime) == 3 and run.params.segments == 2
    for command in COMMANDS:
        args = [a.format(out=tmp_path) for a in command]
        out = cli(args[0], str(bag), *args[1:])
        assert out.returncode == 0, (command, out.stderr)


def test_info_lists_a_wrong_type_and_says_so_in_one_line(tmp_path: Path) -> None:
    topics, _ = BAD_BAGS["a String on state/legs"]
    bag = mcap_bag(tmp_path / "run.mcap", replace(topics, "/state/segments", (
        "/robot1/state/segments", ST, msgdef(ST), [string_cdr("x")])))
    out = cli("info", str(bag))
    assert out.returncode == 0 and "/state/legs" in out.stdout, out
    text = one_line(out, code=0)
    assert text.startswith("crawler-ros: warning: ") and "wrong type" in text
    assert "/state/legs is std_msgs/msg/String, not sensor_msgs/msg/JointState" in text
    assert "/robot1/state/segments is std_msgs/msg/String" in text
    assert cli("info", str(mcap_bag(tmp_path / "good.mcap", good()))).stderr == ""


def test_a_4000_digit_repeat_through_simulate(tmp_path: Path) -> None:
    """documents.py refuses integers beyond 64 bits: end to end, one line."""
    f = tmp_path / "run.json"
    f.write_text('{"crawler": {"stiffness": [1, 1], "rest_length": [1, 1], '
                 '"friction_forward": 1, "friction_backward": 1.5}, "schedule": '
                 f'[{{"repeat": {"9" * 4000}, "steps": [{{"duration": 1, '
                 '"eps_rate": [1, 0]}]}]}')
    text = one_line(cli("simulate", str(f)))
    assert "beyond 64 bits" in text and "4000 digits" in text and len(text) < 300, text
    (tmp_path / "run.yaml").write_text(f.read_text())  # YAML reads JSON too
    text = one_line(cli("simulate", str(tmp_path / "run.yaml")))
    assert "beyond 64 bits" in text and len(text) < 300, text


# -- huge values through every entry point -----------------------------------------------------

def test_cut_and_line_are_bounded_and_idempotent() -> None:
    for text in ("short", "x" * 10_000, "a\nb\x1b[31m" * 5000, ""):
        c, one = cut(text), line(text)
        assert len(c) <= MAX_QUOTE and len(one) <= MAX_LINE
        assert cut(c) == c and line(one) == one
        assert "\n" not in one and "\x1b" not in one
    assert cut("x" * 1000).endswith(" more characters)")
    assert line("a\nb") == "a\\nb"


def test_every_error_class_bounds_its_line() -> None:
    import pickle

    from crawler_ros.documents import DocumentError
    from crawler_ros.sweep.spec import SpecError

    for e in (ConfigError(BIG, BIG), ModelError(BIG, BIG), SpecError(BIG, BIG),
              BagError(BIG), dialect.DialectError(BIG), DocumentError(BIG, BIG)):
        assert len(str(e)) <= MAX_QUOTE + MAX_LINE + 20, type(e)
        again = pickle.loads(pickle.dumps(e))
        assert str(again) == str(e) and type(again) is type(e)


SCHEDULE = ("crawler: {{stiffness: [1, 1], rest_length: [1, 1], friction_forward: {ff}, "
            "friction_backward: 1.5}}\nschedule:\n  - {{duration: {d}, eps_rate: [1, 0]}}\n")


@pytest.mark.parametrize("fields", [{"ff": f"'{BIG}'", "d": "1"}, {"ff": "1", "d": f"'{BIG}'"},
                                    {"ff": "1", "d": "[" + ", ".join(["1"] * 100_000) + "]"}])
def test_a_huge_schedule_field(tmp_path: Path, fields: dict[str, str]) -> None:
    f = tmp_path / "run.yaml"
    f.write_text(SCHEDULE.format(**fields))
    text = one_line(cli("simulate", str(f)))
    assert "more characters" in text and len(text) < 2 * MAX_LINE, text


def test_a_huge_spec_field(tmp_path: Path) -> None:
    f = tmp_path / "spec.yaml"
    f.write_text("crawler: {stiffness: 1.0, rest_length: 1.0, friction_forward: 1.0, "
                 "friction_backward: 1.5}\ngait: {name: backward, amplitude: 6.0, "
                 f"phase_duration: 1.0}}\nperiods: 2\nvary:\n  gait: [backward, {BIG}]\n")
    text = one_line(cli("sweep", str(f), "--out", str(tmp_path / "out")))
    assert "vary.gait[1]" in text and "more characters" in text and len(text) < 2 * MAX_LINE
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args", [["info", "p" * 100_000], ["simulate", "s/" * 50_000],
                                  ["plot", "x" * 100_000, "-o", "y.png"]])
def test_a_huge_cli_argument(args: list[str]) -> None:
    text = one_line(cli(*args))
    assert len(text) < 2 * MAX_LINE, len(text)


def test_a_huge_name_in_a_bag(tmp_path: Path) -> None:
    """A 900 kB namespace (the topic name in the bag) and a 900 kB type name."""
    ns = "/" + "n" * 900_000
    topics = replace(good(ns), f"{ns}/state/legs", (f"{ns}/state/legs", "pkg/msg/" + BIG,
                                                    msgdef(ST), [string_cdr("x")]))
    bag = mcap_bag(tmp_path / "run.mcap", topics)
    for command in (["resim"], ["plot", "-o", str(tmp_path / "f.png")]):
        text = one_line(cli(command[0], str(bag), *command[1:]))
        assert "wrong type" in text and "more characters" in text, text
    out = cli("info", str(bag))
    assert out.returncode == 0 and max(map(len, out.stdout.splitlines())) < 2 * MAX_LINE
    assert len(one_line(out, code=0)) < 2 * MAX_LINE


def test_a_huge_file_name_in_metadata(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    bag.mkdir()
    (bag / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n"
        f"  relative_file_paths: [{'a' * 900_000}.mcap]\n")
    for command in ("info", "resim"):
        assert len(one_line(cli(command, str(bag)))) < MAX_LINE


def test_a_huge_node_parameter(domain: int, tmp_path: Path) -> None:
    """A long name in the node's own params-file section (libyaml's longest key: 1024), a
    900 kB value there, a 100 kB value with -p, and a 100 kB argument rcl cannot parse: each
    refused in one short [FATAL] line."""
    pytest.importorskip("rclpy")
    from ros_helpers import ros_env

    f = tmp_path / "params.yaml"
    f.write_text(f"crawler_sim:\n  ros__parameters:\n    {'n' * 1000}: 1.0\n")
    g = tmp_path / "value.yaml"
    g.write_text(f"crawler_sim:\n  ros__parameters:\n    frame_id: '{BIG}'\n")
    for script, args in (("crawler_sim", ["--params-file", str(f)]),
                         ("crawler_sim", ["--params-file", str(g)]),
                         ("crawler_sim", ["-p", "frame_id:=" + "f" * 100_000]),
                         ("crawler_gait", ["-p", "gait:=[" + "x" * 100_000])):
        out = subprocess.run([str(BIN / script), "--ros-args", *args], capture_output=True,
                             text=True, timeout=60, env=ros_env(domain, tmp_path))
        text = (out.stdout + out.stderr).strip()
        assert out.returncode == 2 and "Traceback" not in text, text[-2000:]
        # rcl itself logs "[ERROR] [rcl]: Failed to parse global arguments" before rclpy
        # raises: that line is rcl's; ours is the one [FATAL] line
        ours = [x for x in text.splitlines() if not x.startswith("[ERROR] [") or
                "[rcl]" not in x]
        assert len(ours) == 1 and ours[0].startswith(f"[FATAL] {script}: "), text[:2000]
        assert len(ours[0]) < MAX_LINE + 100, len(ours[0])
