"""``crawler_replay``'s player controls and its start and end, over real DDS: the replay in
its own process, an rclpy client here; the bags are written with rosbags' serializer."""

from __future__ import annotations

import importlib
import json
import signal
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from readers import TYPESTORE  # noqa: E402
from ros_helpers import hide_package, require_built, wait_until  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from crawler_ros.bag import BagWriter  # noqa: E402
from crawler_ros.nodes import player_controls  # noqa: E402
from crawler_ros.timebase import stamp_ns  # noqa: E402

T0 = 7_000_000_000  # the bags' first log time (ns)
STEP = 100_000_000  # 100 ms between messages


def tick_bag(path: Path, count: int, step: int = STEP) -> list[str]:
    """``count`` std_msgs/String messages m0, m1, ... on /tick, ``step`` ns apart from T0."""
    w = BagWriter(path)
    w.add_topic("/tick", "std_msgs/msg/String")
    texts = [f"m{k}" for k in range(count)]
    for k, text in enumerate(texts):
        w.write("/tick", bytes(TYPESTORE.serialize_cdr(TYPESTORE.types["std_msgs/msg/String"](
            data=text), "std_msgs/msg/String")), T0 + k * step)
    w.close()
    return texts


def test_subscribers_already_running_get_the_head_of_the_bag(client, launch,
                                                              tmp_path: Path) -> None:
    """Default parameters, a subscriber running before the replay starts: the first messages,
    published at once, reach it (they were lost to the default wait_for_subscribers 0)."""
    texts = tick_bag(tmp_path / "bag", 4, step=1_000)  # four messages within 3 us
    ticks = client.subscribe(String, "/tick")
    play = launch("crawler_replay", "--ros-args", "-p", f"bag:={tmp_path / 'bag'}")
    assert play.proc.wait(60) == 0, play.output
    assert wait_until(lambda: len(ticks) == 4, 10.0), (len(ticks), play.output)
    assert [m.data for m in ticks] == texts
    assert "replay finished: 4 messages" in play.output
    assert play.output.count("waiting up to") <= 1  # said once, if at all


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_replay_cut_short_says_so(client, launch, tmp_path: Path, sig: int, code: int) -> None:
    tick_bag(tmp_path / "bag", 100)  # 9.9 s
    ticks = client.subscribe(String, "/tick")
    play = launch("crawler_replay", "--ros-args", "-p", f"bag:={tmp_path / 'bag'}")
    assert wait_until(lambda: len(ticks) >= 3, 30.0), play.output
    assert play.stop(sig) == code, play.output
    assert "replay finished" not in play.output
    line = [x for x in play.output.splitlines() if "stopped before the end" in x]
    assert len(line) == 1 and "of 9.900 s of the bag" in line[0], play.output
    assert "Traceback" not in play.output


def rosbag2_srv() -> Any:
    """rosbag2_interfaces.srv (fails under make test, skips elsewhere, without it)."""
    require_built("rosbag2_interfaces")
    return importlib.import_module("rosbag2_interfaces.srv")


def stamp(ns: int) -> Time:
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def controls_of(client: Any) -> dict[str, list[str]]:
    """The replay's services but those every node has (parameters, type descriptions)."""
    served = client.node.get_service_names_and_types_by_node("crawler_replay", "/")
    return {name: types for name, types in served if not types[0].startswith(
        ("rcl_interfaces/", "type_description_interfaces/"))}


class Progress:
    """The replay's ~/progress as a script reads it (latched: the latest at once)."""

    def __init__(self, client: Any) -> None:
        from crawler_ros.nodes.qos import LATCHED

        self.seen: list[dict[str, Any]] = []
        client.node.create_subscription(String, "/crawler_replay/progress",
                                        lambda m: self.seen.append(json.loads(m.data)),
                                        LATCHED)

    def now(self) -> dict[str, Any]:
        return self.seen[-1] if self.seen else {}


def test_rosbag2_player_services(client, launch, tmp_path: Path) -> None:
    """Every player service with rosbag2's types, from another process, answers as rosbag2's
    player does, and does what it says: paused state, play_next and burst publish exactly
    their messages, a seek lands on the first message at or after its time with /clock
    there, outside the bag it is refused, set_rate refuses <= 0 and sets the pace."""
    srv = rosbag2_srv()
    texts = tick_bag(tmp_path / "bag", 100)
    arrived: list[tuple[float, str]] = []  # (monotonic time it was handled here, text)
    ticks = client.subscribe(String, "/tick",
                             callback=lambda m: arrived.append((time.monotonic(), m.data)))
    clocks = client.subscribe(Clock, "/clock")
    progress = Progress(client)
    play = launch("crawler_replay", "--ros-args", "-p", f"bag:={tmp_path / 'bag'}",
                  "-p", "start_paused:=true", "-p", "hold:=true", "-p", "publish_clock:=true")

    def call(name: str, **fields: Any) -> Any:
        kind = getattr(srv, player_controls.SERVICES[name])
        return client.call(kind, f"/crawler_replay/{name}", kind.Request(**fields), timeout=30)

    def texts_now() -> list[str]:
        return [m.data for m in list(ticks)]

    assert wait_until(lambda: progress.now().get("state") == "paused", 30.0), play.output
    assert "not installed" not in play.output
    want = {f"/crawler_replay/{name}": [f"rosbag2_interfaces/srv/{kind}"]
            for name, kind in player_controls.SERVICES.items()}
    assert wait_until(lambda: controls_of(client) == want, 10.0), controls_of(client)
    assert call("is_paused").paused is True
    assert call("get_rate").rate == 1.0

    # play_next: one message each (answered once it is out), the player stays paused
    for k in range(2):
        assert call("play_next").success is True
        assert wait_until(lambda k=k: len(ticks) == k + 1, 10.0), texts_now()
        assert call("is_paused").paused is True
    assert call("burst", num_messages=3).actually_burst == 3
    assert wait_until(lambda: len(ticks) == 5, 10.0) and texts_now() == texts[:5]
    assert wait_until(lambda: progress.now().get("played") == 5, 10.0), progress.now()
    assert progress.now()["time_ns"] == T0 + 4 * STEP and progress.now()["state"] == "paused"

    # seek: between two messages -> the next one played is the first after the time
    between = T0 + 50 * STEP + STEP // 2
    for outside in (T0 - 1, T0 + 99 * STEP + 1):
        assert call("seek", time=stamp(outside)).success is False
    assert progress.now()["generation"] == 0  # refused: nothing moved
    assert call("seek", time=stamp(between)).success is True
    assert wait_until(lambda: progress.now().get("generation") == 1, 10.0), progress.now()
    assert progress.now()["time_ns"] == between and progress.now()["state"] == "paused"
    assert wait_until(lambda: clocks and stamp_ns(clocks[-1].clock) == between, 10.0)
    assert call("play_next").success is True
    assert wait_until(lambda: len(ticks) == 6, 10.0) and ticks[-1].data == "m51"
    assert wait_until(lambda: stamp_ns(clocks[-1].clock) == T0 + 51 * STEP, 10.0)

    # set_rate: <= 0 refused (the rate stays), then a slow pace
    for bad in (0.0, -1.0, float("nan")):
        assert call("set_rate", rate=bad).success is False
    assert call("get_rate").rate == 1.0
    assert call("set_rate", rate=0.25).success is True
    assert call("get_rate").rate == 0.25
    sent = time.monotonic()
    call("toggle_paused")
    assert call("is_paused").paused is False
    assert call("play_next").success is False  # playing: refused, as rosbag2's
    assert wait_until(lambda: len(ticks) >= 10, 30.0), texts_now()
    # m55 is 0.4 s of the bag after m51 where the player stood: at rate 0.25 it cannot go
    # out before 1.6 s (at rate 1 it would at 0.4 s): a bound that holds whatever the load
    at = next(t for t, text in arrived if text == "m55")
    assert at - sent >= 4 * STEP / 1e9 / 0.25
    call("pause")
    assert call("is_paused").paused is True
    assert call("set_rate", rate=1000.0).success is True
    call("resume")
    assert wait_until(lambda: progress.now().get("state") == "ended", 30.0), progress.now()
    assert wait_until(lambda: len(ticks) == 5 + 49, 10.0), len(ticks)
    assert texts_now() == texts[:5] + texts[51:]
    assert call("is_paused").paused is False  # at the end: neither playing nor paused
    assert call("play_next").success is False and call("burst").actually_burst == 0

    # back to the start; a burst of 0 plays the whole bag at once, and ends it
    assert call("seek", time=stamp(T0)).success is True
    assert call("is_paused").paused is True
    assert call("burst", num_messages=0).actually_burst == 100
    assert wait_until(lambda: len(ticks) == 154, 10.0) and texts_now()[54:] == texts
    assert wait_until(lambda: progress.now().get("state") == "ended", 10.0), progress.now()
    assert play.alive()  # hold: at the end, waiting for a seek
    assert play.stop() == 0, play.output  # played to the end: not cut short
    assert "Traceback" not in play.output


def test_without_rosbag2_interfaces_the_fallback_controls(client, launch, tmp_path: Path,
                                                          monkeypatch) -> None:
    """An install without rosbag2_interfaces (hidden from the replay's Python here): one
    line says so and how to enable them; ~/pause and ~/resume are std_srvs/Trigger, ~/seek
    and ~/set_rate topics, with the same effects; nothing else is served."""
    hide_package("rosbag2_interfaces", tmp_path, monkeypatch)
    texts = tick_bag(tmp_path / "bag", 100)
    ticks = client.subscribe(String, "/tick")
    clocks = client.subscribe(Clock, "/clock")
    progress = Progress(client)
    seek = client.publisher(Time, "/crawler_replay/seek")
    rate = client.publisher(Float64, "/crawler_replay/set_rate")
    play = launch("crawler_replay", "--ros-args", "-p", f"bag:={tmp_path / 'bag'}",
                  "-p", "start_paused:=true", "-p", "hold:=true", "-p", "publish_clock:=true")
    assert wait_until(lambda: progress.now().get("state") == "paused", 30.0), play.output
    lines = [x for x in play.output.splitlines() if "rosbag2_interfaces not installed" in x]
    assert len(lines) == 1, play.output
    assert lines[0].endswith(f"to serve rosbag2's player services, {player_controls.ENABLE}")

    want = {"/crawler_replay/pause": ["std_srvs/srv/Trigger"],
            "/crawler_replay/resume": ["std_srvs/srv/Trigger"]}
    assert wait_until(lambda: controls_of(client) == want, 10.0), controls_of(client)
    assert wait_until(lambda: seek.get_subscription_count() > 0
                      and rate.get_subscription_count() > 0, 10.0)
    seek.publish(stamp(T0 + 50 * STEP))
    assert wait_until(lambda: progress.now().get("generation") == 1, 10.0), progress.now()
    assert wait_until(lambda: clocks and stamp_ns(clocks[-1].clock) == T0 + 50 * STEP, 10.0)
    seek.publish(stamp(T0 - 1))  # outside: refused, said
    assert wait_until(lambda: "seek refused" in play.output, 10.0), play.output
    rate.publish(Float64(data=-1.0))
    rate.publish(Float64(data=1000.0))
    assert wait_until(lambda: progress.now().get("rate") == 1000.0, 10.0), progress.now()
    assert "set_rate refused" in play.output
    answer = client.call(Trigger, "/crawler_replay/resume", Trigger.Request())
    assert answer.success, answer.message
    assert wait_until(lambda: progress.now().get("state") == "ended", 30.0), progress.now()
    assert wait_until(lambda: len(ticks) == 50, 10.0) and [m.data for m in ticks] == texts[50:]
    assert progress.now()["generation"] == 1  # the refused seek moved nothing
    assert not client.call(Trigger, "/crawler_replay/pause", Trigger.Request()).success
    assert play.stop() == 0, play.output
    assert "Traceback" not in play.output

