"""``crawler_replay``'s player controls and its start and end, over real DDS: the replay in
its own process, an rclpy client here; the bags are written with rosbags' serializer."""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from readers import TYPESTORE  # noqa: E402
from ros_helpers import wait_until  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from crawler_ros.bag import BagWriter  # noqa: E402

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


def ns_of(stamp: Any) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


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


def test_player_controls(client, launch, tmp_path: Path) -> None:
    """Paused start, play_next, seek (/clock follows at once), set_rate, resume, the end held;
    every step read back from ~/progress and from what arrives."""
    texts = tick_bag(tmp_path / "bag", 100)
    ticks = client.subscribe(String, "/tick")
    clocks = client.subscribe(Clock, "/clock")
    progress: list[dict[str, Any]] = []
    from crawler_ros.nodes.qos import LATCHED  # what a script would use: the latest at once

    client.node.create_subscription(String, "/crawler_replay/progress",
                                    lambda m: progress.append(json.loads(m.data)), LATCHED)
    seek = client.publisher(Time, "/crawler_replay/seek")
    rate = client.publisher(Float64, "/crawler_replay/set_rate")
    play = launch("crawler_replay", "--ros-args", "-p", f"bag:={tmp_path / 'bag'}",
                  "-p", "start_paused:=true", "-p", "hold:=true", "-p", "publish_clock:=true")

    def call(name: str) -> Any:
        return client.call(Trigger, f"/crawler_replay/{name}", Trigger.Request())

    def now() -> dict[str, Any]:
        return progress[-1] if progress else {}

    assert wait_until(lambda: now().get("state") == "paused", 30.0), play.output
    assert (now()["start_ns"], now()["end_ns"], now()["played"]) == (T0, T0 + 99 * STEP, 0)
    for k in range(2):  # one message each, the player stays paused
        answer = call("play_next")
        assert answer.success, answer.message
        assert wait_until(lambda k=k: now().get("played") == k + 1 and len(ticks) == k + 1,
                          10.0), (now(), len(ticks))
        assert now()["state"] == "paused" and now()["time_ns"] == T0 + k * STEP
    assert [m.data for m in ticks] == texts[:2]

    assert wait_until(lambda: seek.get_subscription_count() > 0, 10.0)
    seek.publish(Time(sec=(T0 + 50 * STEP) // 10**9, nanosec=(T0 + 50 * STEP) % 10**9))
    assert wait_until(lambda: now().get("generation") == 1, 10.0), now()
    assert now()["time_ns"] == T0 + 50 * STEP and now()["state"] == "paused"
    assert wait_until(lambda: clocks and ns_of(clocks[-1].clock) == T0 + 50 * STEP, 10.0)
    assert call("play_next").success
    assert wait_until(lambda: len(ticks) == 3, 10.0)
    assert ticks[-1].data == "m50"  # the first message at the seek time

    assert wait_until(lambda: rate.get_subscription_count() > 0, 10.0)
    rate.publish(Float64(data=-1.0))  # refused: the rate stays
    rate.publish(Float64(data=10.0))
    assert wait_until(lambda: now().get("rate") == 10.0, 10.0), now()
    assert wait_until(lambda: "set_rate refused: rate must be in" in play.output, 10.0)
    assert call("resume").success
    assert not call("play_next").success  # playing: refused, as rosbag2's
    assert wait_until(lambda: now().get("state") == "ended", 30.0), now()
    assert wait_until(lambda: len(ticks) == 2 + 50, 10.0), len(ticks)
    assert [m.data for m in ticks] == texts[:2] + texts[50:]
    assert now()["played"] == 52 and now()["time_ns"] == T0 + 99 * STEP
    stamps = [ns_of(c.clock) for c in clocks]
    assert stamps[-1] == T0 + 99 * STEP and T0 + 49 * STEP not in stamps  # skipped by the seek
    assert play.alive()  # hold: at the end, waiting for a seek
    assert play.stop() == 0, play.output  # played to the end: not cut short
    assert "Traceback" not in play.output
