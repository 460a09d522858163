"""The replay's player engine (``crawler_ros.bag.player``), on a clock of the test's own: no
ROS, no waiting. Expected times are worked out by hand from the rates and times given."""

from __future__ import annotations

import json
import math

import pytest

from crawler_ros.bag.player import (
    ALL_MESSAGES,
    ENDED,
    PAUSED,
    PLAYING,
    Player,
    PlayerError,
    Progress,
)

S = 1_000_000_000  # one second in ns


class Clock:
    """Wall seconds the test moves by hand."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def player(**kw: object) -> tuple[Player, Clock]:
    clock = Clock()
    p = Player(10 * S, 20 * S, monotonic=clock, **kw)  # type: ignore[arg-type]
    p.start()
    return p, clock


def test_messages_are_due_at_their_time_scaled_by_the_rate() -> None:
    p, clock = player(rate=2.0)
    assert p.due_in(10 * S) == 0.0
    assert p.due_in(12 * S) == pytest.approx(1.0)  # 2 s of bag at rate 2
    clock.t += 0.5
    assert p.due_in(12 * S) == pytest.approx(0.5)
    assert p.bag_time_ns() == 11 * S
    clock.t += 100.0
    assert p.bag_time_ns() == 20 * S  # never past the end


def test_start_offset_and_a_clamped_offset() -> None:
    p, _ = player(start_offset_ns=3 * S)
    assert p.bag_time_ns() == 13 * S and p.read_from_ns == 13 * S
    assert p.due_in(14 * S) == pytest.approx(1.0)
    q, _ = player(start_offset_ns=50 * S)
    assert q.read_from_ns == 20 * S


def test_pause_freezes_time_and_resume_goes_on_from_there() -> None:
    p, clock = player()
    clock.t += 1.0
    assert p.pause() and p.state == PAUSED and not p.pause()
    clock.t += 30.0  # paused: nothing is due, time stands
    assert p.bag_time_ns() == 11 * S and p.due_in(11 * S + 1) == math.inf
    assert p.resume() and p.state == PLAYING and not p.resume()
    assert p.due_in(12 * S) == pytest.approx(1.0)  # no jump, no race to catch up
    assert p.toggle() == PAUSED and p.toggle() == PLAYING


def test_a_new_rate_applies_from_now_on() -> None:
    p, clock = player()
    clock.t += 2.0  # bag time 12 s
    assert p.set_rate(4.0) == 4.0
    assert p.bag_time_ns() == 12 * S
    assert p.due_in(16 * S) == pytest.approx(1.0)
    for bad in (0.0, -1.0, float("nan"), float("inf"), 2e6, "2", True, None):
        with pytest.raises(PlayerError):
            p.set_rate(bad)
    assert p.rate == 4.0


def test_seek_moves_the_read_position_and_the_time() -> None:
    p, clock = player()
    clock.t += 5.0
    assert p.seek(12 * S) == 12 * S
    assert p.generation == 1 and p.read_from_ns == 12 * S and p.bag_time_ns() == 12 * S
    assert p.due_in(12 * S) == 0.0 and p.due_in(13 * S) == pytest.approx(1.0)
    assert p.seek(0) == 10 * S and p.seek(99 * S) == 20 * S  # clamped into the bag
    p.pause()
    assert p.seek(15 * S) == 15 * S and p.state == PAUSED  # a seek keeps the pause
    clock.t += 3.0
    assert p.bag_time_ns() == 15 * S
    with pytest.raises(PlayerError):
        p.seek(1.5)  # type: ignore[arg-type]


def test_play_next_publishes_one_message_while_paused() -> None:
    p, clock = player()
    assert not p.play_next()  # playing: refused, as rosbag2's
    p.pause()
    assert p.play_next() and p.stepping
    assert p.due_in(14 * S) == 0.0  # the next one, whenever it is
    p.published(14 * S)
    assert not p.stepping and p.state == PAUSED
    assert p.due_in(15 * S) == math.inf and p.bag_time_ns() == 14 * S
    clock.t += 1.0
    p.resume()
    assert p.due_in(15 * S) == pytest.approx(1.0)  # on from the stepped message


def test_burst_lets_out_that_many_messages_then_stands() -> None:
    p, clock = player()
    p.pause()
    for bad in (0, -1, True, 1.5):
        assert not p.play_next(bad)  # type: ignore[arg-type]
    assert not p.stepping
    assert p.play_next(3)
    for k in range(3):
        assert p.stepping and p.due_in(11 * S + k) == 0.0
        p.published(11 * S + k)
    assert not p.stepping and p.due_in(12 * S) == math.inf and p.paused
    assert p.bag_time_ns() == 11 * S + 2 and p.played == 3
    assert p.play_next(ALL_MESSAGES) and p.stepping
    p.cancel_steps()
    assert not p.stepping and p.due_in(12 * S) == math.inf
    assert p.play_next(ALL_MESSAGES)
    assert not p.at_end() and not p.stepping and p.state == ENDED and not p.paused  # the end
    r, _ = player()
    r.pause()
    assert r.play_next(5) and r.seek(15 * S) == 15 * S and not r.stepping  # a seek ends it


def test_contains_is_the_bag_with_both_ends() -> None:
    p, _ = player()
    assert p.contains(10 * S) and p.contains(20 * S) and p.contains(15 * S)
    assert not p.contains(10 * S - 1) and not p.contains(20 * S + 1) and not p.contains(-1)


def test_the_end_loops_or_ends() -> None:
    p, _ = player(loop=True, start_offset_ns=2 * S)
    assert p.at_end() and p.generation == 1 and p.read_from_ns == 12 * S
    assert p.state == PLAYING
    q, _ = player()
    assert not q.at_end() and q.state == ENDED and q.bag_time_ns() == 20 * S
    assert not q.play_next() and not q.resume()
    assert q.seek(11 * S) == 11 * S and q.state == PAUSED  # back from the end
    assert q.resume()


def test_progress_round_trips_and_refuses_what_it_should() -> None:
    p, clock = player(rate=2.0, bag="run")
    clock.t += 1.0
    p.published(12 * S)
    prog = p.progress()
    assert (prog.state, prog.time_ns, prog.start_ns, prog.end_ns, prog.rate, prog.played) == \
        (PLAYING, 12 * S, 10 * S, 20 * S, 2.0, 1)
    assert prog.fraction == pytest.approx(0.2)
    assert Progress.parse(prog.to_json()) == prog
    good = json.loads(prog.to_json())
    for change in ({"state": "flying"}, {"time_ns": -1}, {"time_ns": 2**63}, {"rate": 0},
                   {"rate": "1"}, {"played": True}, {"start_ns": 30 * S}, {"loop": 1}):
        with pytest.raises(PlayerError):
            Progress.parse(json.dumps({**good, **change}))
    for text in ("", "[]", "{", "x" * 5000, '{"rate": NaN}'):
        with pytest.raises(PlayerError):
            Progress.parse(text)
    missing = dict(good)
    del missing["end_ns"]
    with pytest.raises(PlayerError):
        Progress.parse(json.dumps(missing))


def test_a_bag_that_ends_before_it_starts_is_refused() -> None:
    with pytest.raises(PlayerError):
        Player(2, 1)
    with pytest.raises(PlayerError):
        Player(1, 2, rate=0.0)
