"""The simulation engine without ROS or DDS: every clock mode, by hand-driven time."""

from __future__ import annotations

import math

import pytest

from crawler_ros.model import Crawler, CrawlerParams, ModelError
from crawler_ros.parameters import ConfigError
from crawler_ros.sim import Engine, ManualClock, RunState, SimConfig

PARAMS = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
MS = 1_000_000


def engine(**values: object) -> tuple[Engine, ManualClock]:
    clock = ManualClock()
    return Engine(SimConfig.from_values(values), clock), clock


def texts(e: Engine) -> list[str]:
    return [t for _level, t in e.take_notices()]


def test_wall_mode_ticks_on_the_wall_clock() -> None:
    e, clock = engine(rate=100.0, command_timeout=0.0)
    first = e.poll()
    assert first is not None and first.stamp_ns == clock.stamp_ns() and first.clock_ns is None
    assert first.legs == [0.0, 1.0, 2.0] and first.publish_state
    assert e.poll() is None and e.wait_s() == pytest.approx(0.01)
    e.command_rate([0.0, -2.0])
    clock.advance(0.004)
    assert e.poll() is None  # not due yet
    clock.advance(0.006)
    tick = e.poll()
    assert tick is not None and tick.stamp_ns == first.stamp_ns + 10 * MS
    assert tick.rate == (0.0, -2.0)
    # an independent run of the model over the same interval
    c = Crawler(PARAMS)
    c.advance((0.0, -2.0), 0.01)
    assert tick.legs == c.legs and tick.tension == c.tension
    assert tick.velocity == [(b - a) / 0.01 for a, b in zip([0.0, 1.0, 2.0], c.legs)]
    clock.advance(0.025)  # late: the tick spans the wall time since the last
    late = e.poll()
    assert late is not None and late.stamp_ns == tick.stamp_ns + 25 * MS


def test_sim_mode_exact_steps_and_pacing() -> None:
    e, clock = engine(clock_mode="sim", rate=50.0, real_time_factor=2.0)
    start = e.poll()
    assert start is not None and start.stamp_ns == 0 and start.clock_ns == 0
    assert e.wait_s() == pytest.approx(0.01)  # 20 ms of sim time at twice real time
    clock.advance(0.01)
    tick = e.poll()
    assert tick is not None and tick.stamp_ns == 20 * MS and tick.clock_ns == 20 * MS
    fast, fclock = engine(clock_mode="sim", rate=1000.0, real_time_factor=0.0)
    stamps = [t.stamp_ns for t in (fast.poll() for _ in range(5)) if t is not None]
    assert stamps == [0, MS, 2 * MS, 3 * MS, 4 * MS]  # as fast as possible: no waiting
    assert fast.wait_s() == 0.0


def test_lockstep_waits_for_a_controller_then_answers_and_holds() -> None:
    e, clock = engine(clock_mode="lockstep", rate=10.0, real_time_factor=0.0,
                      lockstep_timeout=1.0, command_timeout=0.0)
    for _ in range(3):
        assert e.poll() is None
        clock.advance(5.0)
    said = texts(e)
    assert len(said) == 1 and "waiting for a controller on actuation/eps_rate" in said[0]
    assert e.state is RunState.WAITING
    e.set_controller(True)
    start = e.poll()  # at once, no timeout to sit out
    assert start is not None and start.clock_ns == 0 and start.stamp_ns == 0
    assert e.poll() is None  # no answer yet
    e.command_rate([1.0, 0.0])
    tick = e.poll()
    assert tick is not None and tick.stamp_ns == 100 * MS and tick.clock_ns == 100 * MS
    assert tick.rate == (1.0, 0.0)
    assert e.poll() is None  # waits for the answer to t = 0.1
    clock.advance(1.01)  # a controller that is there but silent: timeout, last command
    late = e.poll()
    assert late is not None and late.rate == (1.0, 0.0) and e.lockstep_timeouts == 1
    assert any("no command within 1 s" in t for t in texts(e))
    e.set_controller(False)  # the controller went away: time holds, said once
    for _ in range(3):
        clock.advance(2.0)
        assert e.poll() is None
    assert e.state is RunState.HOLDING and e.ticks == 2
    said = texts(e)
    assert len(said) == 1 and "waiting for a controller" in said[0]
    e.set_controller(True)
    again = e.poll()  # /clock again at the same time, for the new controller
    assert again is not None and again.clock_ns == 200 * MS and not again.publish_state
    e.command_rate([0.0, 0.0])
    assert e.poll().stamp_ns == 300 * MS  # type: ignore[union-attr]


def test_lockstep_pacing_at_real_time_factor() -> None:
    e, clock = engine(clock_mode="lockstep", rate=10.0, real_time_factor=1.0)
    e.set_controller(True)
    assert e.poll() is not None
    e.command_rate([0.0, 0.0])
    assert e.poll() is None and e.wait_s() == pytest.approx(0.1)
    clock.advance(0.1)
    assert e.poll() is not None


def test_watchdog_zeroes_rates_once_and_rearms() -> None:
    e, clock = engine(clock_mode="sim", rate=10.0, real_time_factor=0.0, command_timeout=0.25)
    e.poll()
    e.command_rate([0.5, 0.0])
    rates = [e.poll().rate for _ in range(5)]  # type: ignore[union-attr]
    assert rates == [(0.5, 0.0)] * 2 + [(0.0, 0.0)] * 3  # t = 0.3 > 0.25: zero
    said = texts(e)
    assert sum("no valid command for 0.25 s" in t for t in said) == 1
    e.command_rate([0.0, 0.5])
    assert e.poll().rate == (0.0, 0.5)  # type: ignore[union-attr]
    assert any("watchdog re-armed" in t for t in texts(e))


def test_pause_step_reset() -> None:
    e, clock = engine(clock_mode="sim", rate=20.0, real_time_factor=0.0, command_timeout=0.0)
    e.poll()
    e.command_rate([0.0, -2.0])
    e.poll()
    assert e.step()[0] is False
    e.pause(True)
    assert e.poll() is None and e.wait_s() == math.inf
    ok, _msg, tick = e.step()
    assert ok and tick is not None and tick.stamp_ns == 100 * MS and tick.publish_state
    assert e.poll() is None
    res = e.reset()
    assert res.reset and res.legs == [0.0, 1.0, 2.0] and res.eps == [0.0, 0.0]
    assert res.stamp_ns == 100 * MS  # time goes on
    e.pause(False)
    assert e.poll().rate == (0.0, 0.0)  # type: ignore[union-attr]


def test_start_paused_publishes_nothing_until_resumed() -> None:
    e, _clock = engine(clock_mode="lockstep", start_paused=True)
    e.set_controller(True)
    assert e.poll() is None and e.state is RunState.PAUSED
    e.pause(False)
    assert e.poll().clock_ns == 0  # type: ignore[union-attr]


def test_wall_resume_books_the_pause_as_a_zero_rate_tick() -> None:
    e, clock = engine(rate=100.0, command_timeout=0.0)
    first = e.poll()
    e.command_rate([1.0, 0.0])
    e.pause(True)
    clock.advance(3.0)
    booked = e.pause(False)
    assert booked is not None and booked.rate == (0.0, 0.0)
    assert booked.stamp_ns == first.stamp_ns + 3000 * MS  # type: ignore[union-attr]


def test_rate_change_takes_effect_at_once() -> None:
    e, clock = engine(rate=100.0)
    e.poll()
    e.apply(e.validate({"rate": 1e-3}))
    assert e.wait_s() == pytest.approx(1000.0)
    clock.advance(0.5)
    e.apply(e.validate({"rate": 100.0}))
    assert e.wait_s() == 0.0  # not the 1000 s of the old period
    assert e.poll() is not None


@pytest.mark.parametrize("values,message", [
    ({"friction_forward": [0.0]}, "'friction_forward[0]': must be > 0"),
    ({"stiffness": [1.0]}, "one value per segment"),
    ({"rate": "fast"}, "parameter 'rate': expected a double"),
    ({"periods": 2}, None),  # not ours: ignored
    ({"initial_legs": [0.0, 5.0, 6.0]}, "outside the stasis domain"),
    ({"initial_eps": [0.0]}, "initial_eps"),
    ({"use_sim_time": True}, "clock_mode wall runs on wall time"),
    ({"eps_rate_limit": 200.0}, "must be <= max_eps_rate 100"),
    ({"friction_backward": [1.2]}, "outside the stasis domain"),  # the crawler is at 1.5
])
def test_parameter_validation(values: dict, message: str | None) -> None:
    e, _clock = engine(command_timeout=0.0)
    e.poll()
    e.command_rate([0.0, -2.0])
    for _ in range(100):
        e.clock.advance(0.01)  # type: ignore[attr-defined]
        e.poll()
    if message is None:
        e.validate(values)
        return
    with pytest.raises((ConfigError, ModelError), match=None) as err:
        e.validate(values)
    assert message in str(err.value)


def test_use_sim_time_accepted_in_sim_modes() -> None:
    SimConfig.from_values({"clock_mode": "sim", "use_sim_time": True})


@pytest.mark.parametrize("data,reason", [
    ([1.0], "expected 2 values, got 1"), ([], "expected 2 values, got 0"),
    ([math.nan, 0.0], "eps_rate[0]: must be finite"),
    ([0.0, -math.inf], "eps_rate[1]: must be finite"),
    ([11.0, 0.0], "exceeds max_eps_rate 10"),
])
def test_bad_rates_rejected_and_counted(data: list[float], reason: str) -> None:
    e, _clock = engine(max_eps_rate=10.0)
    with pytest.raises(ModelError, match=None) as err:
        e.command_rate(data)
    assert reason in str(err.value) and e.rejected == 1 and e.accepted == 0
    assert reason in e.last_rejection


def test_rejection_flood_is_summarised() -> None:
    e, clock = engine()
    for _ in range(50):
        with pytest.raises(ModelError):
            e.command_rate([1.0])
    said = texts(e)
    assert len(said) == 20
    clock.advance(1.0)
    e.flush_rejections()
    assert texts(e) == ["rejected 30 more commands in the last second (last: "
                        "eps_rate: expected 2 values, got 1)"]


def test_latest_command_wins() -> None:
    e, _clock = engine(clock_mode="sim", real_time_factor=0.0, command_timeout=0.0)
    e.poll()
    for k in range(1000):
        e.command_rate([0.001 * (k % 7), -0.5])
    e.command_rate([0.25, 0.25])
    assert e.poll().rate == (0.25, 0.25)  # type: ignore[union-attr]


def test_publish_every_and_marker_rate() -> None:
    e, clock = engine(clock_mode="sim", real_time_factor=0.0, publish_every=3, marker_rate=10.0)
    ticks = [e.poll() for _ in range(7)]
    assert [t.publish_state for t in ticks] == [True, False, False, True, False, False, True]
    assert [t.publish_markers for t in ticks if t.publish_state] == [True, False, False]
    clock.advance(0.1)
    assert [e.poll() for _ in range(3)][-1].publish_markers  # type: ignore[union-attr]


def test_events_are_stamped_exactly_within_the_tick() -> None:
    e, _clock = engine(clock_mode="sim", rate=1.0, real_time_factor=0.0, command_timeout=0.0)
    e.poll()
    e.command_rate([0.0, -2.0])
    tick = e.poll()
    # by hand: T_2 = 2 t, T_1 = 0, so the force on leg 2, T_1 - T_2, reaches -F+ = -1 at
    # t = 0.5 s and leg 2 (index 1) slides forward from then on
    assert tick is not None and [(r.leg, r.before, r.after) for r in tick.events] == [
        (1, "0", "+")]
    assert tick.events[0].stamp_ns == 500 * MS


def test_target_reached_inside_a_tick() -> None:
    e, _clock = engine(clock_mode="sim", rate=10.0, real_time_factor=0.0, eps_rate_limit=1.0,
                       command_timeout=0.01)
    e.poll()
    e.command_target([0.25, -0.1])
    eps = [e.poll().eps for _ in range(4)]  # type: ignore[union-attr]
    assert eps[0] == pytest.approx([0.1, -0.1], abs=1e-15)
    assert eps[1] == pytest.approx([0.2, -0.1], abs=1e-15)
    assert eps[2] == pytest.approx([0.25, -0.1], abs=1e-15)
    assert eps[3] == pytest.approx([0.25, -0.1], abs=1e-15)  # held (no watchdog on targets)
    c = Crawler(PARAMS)
    for rate, dt in [((1.0, -1.0), 0.1), ((1.0, 0.0), 0.1), ((1.0, 0.0), 0.05),
                     ((0.0, 0.0), 0.05)]:
        c.advance(rate, dt)
    assert e.crawler.legs == pytest.approx(c.legs, abs=1e-12)


def test_trajectory_follows_the_interpolation() -> None:
    e, _clock = engine(clock_mode="sim", rate=10.0, real_time_factor=0.0, command_timeout=0.0)
    e.poll()
    # from eps (0, 0) at t = 0: segment_2 to 0.3 at 0.3 s, then to 0.1 at 0.5 s; segment_1 held
    e.command_trajectory(["segment_2"], [(300 * MS, [0.3], [], []),
                                         (500 * MS, [0.1], [1.0, -1.0][1:], [])], 0)
    got = [e.poll().eps[1] for _ in range(7)]  # type: ignore[union-attr]
    want = [0.1, 0.2, 0.3, 0.2, 0.1, 0.1, 0.1]
    assert got == pytest.approx(want, abs=1e-12)
    assert e.crawler.eps[0] == 0.0


@pytest.mark.parametrize("names,points,reason", [
    (["segment_3"], [(MS, [0.1], [], [])], "unknown joint"),
    (["segment_1", "segment_1"], [(MS, [0.1, 0.1], [], [])], "named twice"),
    (["segment_1"], [(-1, [0.1], [], [])], "negative"),
    (["segment_1"], [(0, [0.1], [], [])], "eps cannot jump"),
    (["segment_1"], [(2 * MS, [0.001], [], []), (MS, [0.002], [], [])],
     "times must increase"),
    (["segment_1"], [(MS, [math.nan], [], [])], "must be finite"),
    (["segment_1"], [(MS, [1.0], [], [])], "needs |eps_rate| 1000 > max_rate 10"),
    (["segment_1"], [(100 * MS, [0.1], [5.0], [])], "is not the slope"),
    (["segment_1"], [(100 * MS, [0.1], [], [2.0])], "must be 0"),
    (["segment_1"], [(100 * MS, [0.1, 0.2], [], [])], "expected 1 values"),
    (["segment_1"], [(100 * MS, [0.1], [0.0, 1.0], [])], "velocities: expected 1 values"),
    ([], [(MS, [], [], [])], "empty"),
    (["segment_1"], [], "no points"),
])
def test_bad_trajectories_rejected(names: list[str], points: list, reason: str) -> None:
    e, _clock = engine(max_eps_rate=10.0)
    e.poll()
    with pytest.raises(ModelError, match=None) as err:
        e.command_trajectory(names, points, 0)
    assert reason in str(err.value) and e.rejected == 1


def test_trajectory_stamped_in_the_future_and_replaced() -> None:
    e, _clock = engine(clock_mode="sim", rate=10.0, real_time_factor=0.0, command_timeout=0.0)
    e.poll()
    # stamped at t = 0.2 s: from now (t = 0) the interpolation runs to (0.4, 0.2) at 0.4 s
    e.command_trajectory(["segment_2", "segment_1"], [(200 * MS, [0.2, 0.4], [], [])],
                         200 * MS)
    got = [e.poll().eps for _ in range(2)]  # type: ignore[union-attr]
    assert got == [pytest.approx([0.1, 0.05], abs=1e-12), pytest.approx([0.2, 0.1], abs=1e-12)]
    # sent again (as a lock-step controller answers): the same motion, the past points skipped
    for _ in range(2):
        e.command_trajectory(["segment_2", "segment_1"], [(100 * MS, [0.1, 0.2], [], []),
                                                          (300 * MS, [0.2, 0.4], [], [])],
                             100 * MS)
        got.append(e.poll().eps)  # type: ignore[union-attr]
    assert got[2:] == [pytest.approx([0.3, 0.15], abs=1e-12),
                       pytest.approx([0.4, 0.2], abs=1e-12)]
    with pytest.raises(ModelError, match="every point is in the past"):
        e.command_trajectory(["segment_1"], [(100 * MS, [0.4], [], [])], 100 * MS)
    # a new trajectory replaces the rest of the old one, from where eps is now
    e.command_trajectory(["segment_1"], [(100 * MS, [0.0], [], [])], 0)
    got = [e.poll().eps for _ in range(2)]  # type: ignore[union-attr]
    assert got == [pytest.approx([0.0, 0.2], abs=1e-12), pytest.approx([0.0, 0.2], abs=1e-12)]


def test_consistent_velocities_accepted() -> None:
    e, _clock = engine()
    e.poll()
    e.command_trajectory(["segment_1"], [(100 * MS, [0.1], [1.0], [0.0]),
                                         (200 * MS, [0.1], [0.0], [])], 0)
    assert e.accepted == 1
