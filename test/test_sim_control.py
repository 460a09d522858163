"""Simulation control, FollowJointTrajectory goals and joint commands in the engine, without
ROS or DDS: states and transitions, step-k in every clock mode, reset scopes, goals with
their error codes and tolerances, the exact pieces of a tick."""

from __future__ import annotations

import math

import pytest
from reference import interpolation

from crawler_ros.model import Crawler, CrawlerParams, ModelError
from crawler_ros.sim import Engine, ManualClock, SimConfig
from crawler_ros.sim import control as C  # noqa: N812 - the codes read as C.OK
from crawler_ros.sim import goals as G  # noqa: N812 - G.SUCCESSFUL
from crawler_ros.sim.control import Scope, SimState

PARAMS = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
MS = 1_000_000


def engine(**values: object) -> tuple[Engine, ManualClock]:
    clock = ManualClock()
    return Engine(SimConfig.from_values(values), clock), clock


def sim(**values: object) -> Engine:
    values = {"clock_mode": "sim", "rate": 10.0, "real_time_factor": 0.0,
              "command_timeout": 0.0, **values}
    return engine(**values)[0]


def run_steps(e: Engine, limit: int = 1000) -> list:
    """Poll until the step request is done (bounded); the ticks made."""
    out = []
    for _ in range(limit):
        if e.stepping is None:
            break
        tick = e.poll()
        if tick is not None:
            out.append(tick)
    return out


# -- states and transitions -----------------------------------------------------------------

@pytest.mark.parametrize("start,target,code", [
    (SimState.PLAYING, SimState.PLAYING, C.ALREADY_IN_TARGET_STATE),
    (SimState.PLAYING, SimState.PAUSED, C.OK),
    (SimState.PLAYING, SimState.STOPPED, C.OK),
    (SimState.PAUSED, SimState.PAUSED, C.ALREADY_IN_TARGET_STATE),
    (SimState.PAUSED, SimState.PLAYING, C.OK),
    (SimState.PAUSED, SimState.STOPPED, C.OK),
    (SimState.STOPPED, SimState.STOPPED, C.ALREADY_IN_TARGET_STATE),
    (SimState.STOPPED, SimState.PAUSED, C.INCORRECT_TRANSITION),
    (SimState.STOPPED, SimState.PLAYING, C.OK),
    (SimState.PLAYING, SimState.NO_WORLD, C.FEATURE_UNSUPPORTED),
    (SimState.PAUSED, SimState.LOADING_WORLD, C.FEATURE_UNSUPPORTED),
    (SimState.PLAYING, 17, C.FEATURE_UNSUPPORTED),
    (SimState.PLAYING, SimState.QUITTING, C.OK),
])
def test_transitions_and_codes(start: SimState, target: int, code: int) -> None:
    e = sim(start_paused=start is SimState.STOPPED)
    if start is not SimState.STOPPED:
        e.poll()
        e.poll()
    if start is SimState.PAUSED:
        e.set_state(SimState.PAUSED)
    assert e.sim_state() is start
    outcome, _ticks = e.set_state(target)
    assert outcome.code == code, outcome
    if code == C.OK:
        assert e.sim_state() is SimState(target)
    else:
        assert e.sim_state() is start and outcome.message


def test_stop_resets_time_and_state_and_play_goes_on_from_there() -> None:
    e = sim()
    e.poll()
    e.command_rate([0.0, -4.0])
    for _ in range(5):
        e.poll()
    assert e.stamp_ns == 500 * MS and e.crawler.legs != [0.0, 1.0, 2.0]
    outcome, ticks = e.set_state(SimState.STOPPED)
    assert outcome.ok and len(ticks) == 1
    (reset,) = ticks
    assert reset.reset and reset.reset_scope == "all" and reset.stamp_ns == 0
    assert reset.clock_ns == 0 and reset.legs == [0.0, 1.0, 2.0] and reset.eps == [0.0, 0.0]
    assert e.poll() is None and e.sim_state() is SimState.STOPPED
    assert e.set_state(SimState.PLAYING)[0].ok
    tick = e.poll()
    assert tick is not None and tick.stamp_ns == 100 * MS and tick.rate == (0.0, 0.0)


def test_start_paused_is_stopped_and_a_step_makes_it_paused() -> None:
    e = sim(start_paused=True)
    assert e.sim_state() is SimState.STOPPED
    assert e.begin_steps(1, "a").ok
    ticks = run_steps(e)
    assert [t.stamp_ns for t in ticks] == [100 * MS] and e.sim_state() is SimState.PAUSED
    assert e.step_outcomes.pop("a").ok


# -- step k ------------------------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["wall", "sim", "lockstep"])
def test_step_k_makes_exactly_k_ticks_then_holds(mode: str) -> None:
    e, clock = engine(clock_mode=mode, rate=20.0, command_timeout=0.0, start_paused=True,
                      lockstep_timeout=5.0)
    e.set_controller(True)
    if mode != "lockstep":
        e.command_rate([0.0, -1.0])
    outcome = e.begin_steps(7, "req")
    assert outcome.ok
    ticks = []
    for _ in range(50):  # bounded; in lockstep the controller answers every /clock
        tick = e.poll()
        if tick is not None:
            ticks.append(tick)
            if mode == "lockstep":
                e.command_rate([0.0, -1.0])
        if e.stepping is None:
            break
    stamps = [t.stamp_ns for t in ticks]
    assert stamps == [k * 50 * MS for k in range(1, 8)]  # k/rate of sim time, from 0
    assert all(t.publish_state for t in ticks)
    assert [t.stepped for t in ticks] == [("req", k, 7) for k in range(1, 8)]
    if mode != "wall":
        assert [t.clock_ns for t in ticks] == stamps  # one /clock per step
    assert e.step_outcomes.pop("req") == C.Outcome(C.OK, "7 steps")
    clock.advance(10.0)
    assert e.poll() is None and e.sim_state() is SimState.PAUSED  # paused again
    c = Crawler(PARAMS)
    for _ in range(7):
        c.advance((0.0, -1.0), 0.05)
    assert ticks[-1].legs == pytest.approx(c.legs, abs=1e-12)


def test_lockstep_steps_wait_for_the_answer_or_the_timeout() -> None:
    e, clock = engine(clock_mode="lockstep", rate=10.0, start_paused=True,
                      lockstep_timeout=1.0, command_timeout=0.0)
    e.set_controller(True)
    assert e.begin_steps(3, "s").ok
    assert e.poll().stamp_ns == 100 * MS  # type: ignore[union-attr]
    assert e.poll() is None and e.wait_s() == pytest.approx(1.0)  # waits for the answer
    e.command_rate([0.5, 0.0])
    second = e.poll()
    assert second is not None and second.rate == (0.5, 0.0)
    clock.advance(1.01)  # no answer: the timeout, then the last command
    third = e.poll()
    assert third is not None and third.stamp_ns == 300 * MS and e.stepping is None
    e.set_controller(False)  # no controller: nobody to wait for
    assert e.begin_steps(2, "t").ok
    assert [t.stamp_ns for t in run_steps(e)] == [400 * MS, 500 * MS]


@pytest.mark.parametrize("steps,code,text", [
    (-1, C.OPERATION_FAILED, ">= 0"),
    (2**62, C.OPERATION_FAILED, "2^31 s"),
])
def test_bad_step_requests(steps: int, code: int, text: str) -> None:
    e = sim(start_paused=True)
    outcome = e.begin_steps(steps, "x")
    assert outcome.code == code and text in outcome.message and e.stepping is None


def test_steps_refused_while_playing_or_stepping_and_cancelled_at_a_boundary() -> None:
    e = sim()
    e.poll()
    playing = e.begin_steps(3, "a")
    assert playing.code == C.OPERATION_FAILED and "not paused" in playing.message
    e.set_state(SimState.PAUSED)
    assert e.begin_steps(0, "zero").ok and e.step_outcomes.pop("zero").ok
    assert e.begin_steps(10, "a").ok
    busy = e.begin_steps(1, "b")
    assert busy.code == C.INCORRECT_STATE and "10 of 10" in busy.message
    e.poll()
    e.poll()
    assert e.cancel_steps("a") == 2
    assert e.step_outcomes.pop("a") == C.Outcome(C.OK, "canceled after 2 of 10 steps")
    assert e.poll() is None and e.stamp_ns == 200 * MS
    assert e.begin_steps(5, "c").ok
    e.poll()
    e.set_state(SimState.PLAYING)  # playing interrupts a step request
    outcome = e.step_outcomes.pop("c")
    assert outcome.code == C.OPERATION_FAILED and "after 1 of 5" in outcome.message


# -- resets ------------------------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["wall", "sim", "lockstep"])
@pytest.mark.parametrize("scope", [C.SCOPE_DEFAULT, C.SCOPE_TIME, C.SCOPE_STATE, C.SCOPE_ALL,
                                   C.SCOPE_TIME | C.SCOPE_STATE])
def test_reset_scopes_in_every_clock_mode(mode: str, scope: int) -> None:
    e, clock = engine(clock_mode=mode, rate=10.0, real_time_factor=0.0, command_timeout=0.0,
                      initial_eps=[0.1, -0.2], lockstep_timeout=5.0)
    e.set_controller(True)
    e.poll()
    for _ in range(4):
        e.command_rate([0.0, -2.0])
        clock.advance(0.1)
        e.poll()
    before_stamp, before_legs = e.stamp_ns, e.crawler.legs
    initial = Crawler(PARAMS, [0.1, -0.2])
    parsed = C.reset_scope(scope, mode)
    if mode == "wall" and scope in (C.SCOPE_TIME, C.SCOPE_TIME | C.SCOPE_STATE):
        assert isinstance(parsed, C.Outcome) and parsed.code == C.FEATURE_UNSUPPORTED
        return
    assert isinstance(parsed, Scope)
    res = e.reset(parsed)
    assert res.reset and res.publish_state and res.rate == (0.0, 0.0)
    if parsed.state:
        assert res.legs == initial.legs and res.eps == initial.eps  # exactly
        assert res.tension == initial.tension
    else:
        assert res.legs == before_legs
    if parsed.time:
        assert mode != "wall" and res.stamp_ns == 0 and res.clock_ns == 0
        assert res.epoch == 1
    else:
        assert res.stamp_ns == before_stamp and res.clock_ns is None
    if mode == "lockstep":
        if parsed.time:
            assert e.poll() is None  # waits for the answer to /clock 0
        e.command_rate([0.0, 0.0])
    clock.advance(0.1)
    nxt = e.poll()
    assert nxt is not None
    assert nxt.stamp_ns == (100 * MS if parsed.time else before_stamp + 100 * MS) or \
        mode == "wall"
    assert C.features(mode).count(C.Feature.SIMULATION_RESET_TIME) == (mode != "wall")


@pytest.mark.parametrize("scope,text", [(C.SCOPE_SPAWNED, "SCOPE_SPAWNED"),
                                        (8, "scope bits 0x8"), (C.SCOPE_STATE | 16, "0x10")])
def test_unsupported_scopes(scope: int, text: str) -> None:
    out = C.reset_scope(scope, "sim")
    assert isinstance(out, C.Outcome) and out.code == C.FEATURE_UNSUPPORTED and text in out.message


# -- FollowJointTrajectory -------------------------------------------------------------------

def request(names=("segment_1", "segment_2"), points=((300 * MS, [0.3, -0.3], [], [], []),),
            **kw: object) -> G.GoalRequest:
    return G.GoalRequest(tuple(names), tuple(points), **kw)  # type: ignore[arg-type]


def test_goal_followed_exactly_with_feedback_every_tick() -> None:
    e = sim(rate=20.0)
    e.poll()
    pts = ((130 * MS, [0.26, -0.13], [], [], []), (400 * MS, [-0.01, 0.4], [], [], []))
    assert e.follow_trajectory("g1", request(points=pts)) is None
    knots = [(0.0, [0.0, 0.0]), (0.13, [0.26, -0.13]), (0.4, [-0.01, 0.4])]
    fbs = []
    for k in range(1, 10):
        tick = e.poll()
        assert tick is not None
        t = k * 0.05
        assert tick.eps == pytest.approx(interpolation(t, knots), abs=1e-12)
        if tick.feedback is not None:
            gid, fb = tick.feedback
            assert gid == "g1"
            fbs.append(fb)
    assert len(fbs) == 8  # every tick until the goal ends, at t = 0.4
    assert fbs[0].stamp_ns == 50 * MS and fbs[0].time_from_start_ns == 50 * MS
    assert max(abs(x) for fb in fbs for x in fb.error[0]) <= 1e-12
    assert fbs[-1].desired[1] == [0.0, 0.0] and fbs[-1].actual[1] == [0.0, 0.0]
    outcome = e.goal_outcomes.pop("g1")
    assert outcome.code == G.SUCCESSFUL and "t=0.4 s" in outcome.message
    assert e.goal is None


def test_pieces_reproduce_the_tick_exactly() -> None:
    e = sim(rate=10.0)
    e.poll()
    e.follow_trajectory("g", request(points=((130 * MS, [0.26, -0.13], [], [], []),)))
    c = Crawler(PARAMS)
    for _ in range(3):
        tick = e.poll()
        assert tick is not None
        if tick.pieces is None:
            c.advance(tick.rate, 0.1)
        else:
            assert len(tick.pieces) == 2 and sum(d for _r, d in tick.pieces) == \
                pytest.approx(0.1, abs=1e-15)
            for rate, dur in tick.pieces:
                c.advance(rate, dur)
        assert c.legs == tick.legs and c.tension == tick.tension  # bit for bit


@pytest.mark.parametrize("req,code,text", [
    (request(names=()), G.INVALID_JOINTS, "no joint names"),
    (request(names=("segment_9",)), G.INVALID_JOINTS, "unknown joint 'segment_9'"),
    (request(names=("segment_1", "segment_1")), G.INVALID_JOINTS, "named twice"),
    (request(multi_dof="multi_dof_trajectory"), G.INVALID_JOINTS, "no multi-DOF"),
    (request(points=()), G.INVALID_GOAL, "no points"),
    (request(points=((MS, [0.1, 0.1], [], [], [1.0, 1.0]),)), G.INVALID_GOAL, "effort"),
    (request(stamp_ns=50 * MS, points=((10 * MS, [0.0, 0.0], [], [], []),)),
     G.OLD_HEADER_TIMESTAMP, "before now"),
    (request(points=((MS, [0.1, 0.1], [1.0, 1.0], [], []),)), G.INVALID_GOAL,
     "velocity of segment_1 is 1, not 0"),
    (request(points=((2 * MS, [0.0, 0.0], [], [], []), (MS, [0.0, 0.0], [], [], []))),
     G.INVALID_GOAL, "times must increase"),
    (request(points=((MS, [1.0, 0.0], [], [], []),)), G.INVALID_GOAL, "max_rate 100"),
    (request(points=((MS, [math.nan, 0.0], [], [], []),)), G.INVALID_GOAL, "finite"),
    (request(path_tolerance=(("segment_7", 0.1, 0.0, 0.0),)), G.INVALID_JOINTS,
     "path_tolerance: unknown joint"),
    (request(goal_tolerance=(("segment_1", -0.5, 0.0, 0.0),)), G.INVALID_GOAL, "-1 for none"),
])
def test_goal_error_codes(req: G.GoalRequest, code: int, text: str) -> None:
    e = sim()
    e.poll()
    e.poll()  # t = 0.1 s
    outcome = e.follow_trajectory("bad", req)
    assert outcome is not None and outcome.code == code and text in outcome.message, outcome
    assert e.goal is None and e.drive.kind == "rate"


def test_preemption_cancel_and_reset_end_goals() -> None:
    e = sim()
    e.poll()
    e.follow_trajectory("a", request(points=((1000 * MS, [0.5, 0.5], [], [], []),)))
    e.poll()
    e.follow_trajectory("b", request(points=((1000 * MS, [-0.5, 0.5], [], [], []),)))
    old = e.goal_outcomes.pop("a")
    assert old.code == G.INVALID_GOAL and "preempted by goal b" in old.message
    e.poll()
    held = e.crawler.eps
    assert e.cancel_goal("b") and not e.cancel_goal("b")
    assert e.goal_outcomes.pop("b").code == G.SUCCESSFUL  # canceled (the status says so)
    for _ in range(3):
        assert e.poll().eps == held  # type: ignore[union-attr]
    e.follow_trajectory("c", request(points=((1000 * MS, [0.5, 0.5], [], [], []),)))
    e.reset()
    assert e.goal_outcomes.pop("c").code == G.INVALID_GOAL and e.goal is None


def test_tolerances_are_violated_only_when_another_command_takes_over() -> None:
    e = sim()
    e.poll()
    tol = (("segment_1", 0.05, 0.0, 0.0), ("segment_2", 0.05, 0.0, 0.0))
    e.follow_trajectory("p", request(points=((1000 * MS, [0.5, 0.5], [], [], []),),
                                     path_tolerance=tol))
    for _ in range(3):
        e.poll()
    assert e.goal is not None
    e.command_rate([0.0, 0.0])  # actuation/eps_rate takes over: eps stops, the path goes on
    for _ in range(5):
        e.poll()
        if e.goal is None:
            break
    outcome = e.goal_outcomes.pop("p")
    assert outcome.code == G.PATH_TOLERANCE_VIOLATED
    assert "segment_1 position error" in outcome.message
    assert "actuation/eps_rate took eps over at t=0.3 s" in outcome.message
    # goal tolerance with goal_time_tolerance: a target that arrives late, within the time
    e2 = sim(eps_rate_limit=1.0)
    e2.poll()
    e2.follow_trajectory("q", request(points=((200 * MS, [0.2, 0.0], [], [], []),),
                                      goal_tolerance=(("segment_1", 0.01, 0.0, 0.0),),
                                      goal_time_tolerance_ns=250 * MS))
    e2.poll()  # t = 0.1: eps 0.1
    e2.command_target([0.2, 0.0])  # at 1/s: arrives at t = 0.2, but from t = 0.1 at 0.1/0.1
    e2.command_target([0.0, 0.0])  # and then back home: the goal position is never reached
    for _ in range(10):
        e2.poll()
        if e2.goal is None:
            break
    late = e2.goal_outcomes.pop("q")
    assert late.code == G.GOAL_TOLERANCE_VIOLATED and "goal_time_tolerance 0.25 s" in late.message
    assert e2.stamp_ns == 500 * MS  # decided at the first tick more than 0.25 s late


# -- joint_commands ----------------------------------------------------------------------------

@pytest.mark.parametrize("names,pos,vel,eff,text", [
    ([], [], [], [], "empty"),
    (["segment_3"], [0.1], [], [], "unknown joint"),
    (["segment_1", "segment_1"], [0.1, 0.1], [], [], "named twice"),
    (["segment_1"], [], [], [], "neither positions nor velocities"),
    (["segment_1"], [0.1], [], [1.0], "effort is not a command"),
    (["segment_1"], [0.1, 0.2], [], [], "expected 1 values"),
    (["segment_1"], [math.inf], [], [], "must be finite"),
    (["segment_1"], [], [200.0], [], "exceeds max_eps_rate 100"),
])
def test_bad_joint_commands(names, pos, vel, eff, text: str) -> None:
    e = sim()
    with pytest.raises(ModelError, match=None) as err:
        e.command_joints(names, pos, vel, eff)
    assert text in str(err.value) and e.rejected == 1


def test_joint_commands_positions_are_targets_velocities_are_rates() -> None:
    e = sim(eps_rate_limit=1.0)
    e.poll()
    e.command_joints(["segment_2"], [0.15], [3.0], [])  # velocities checked, not used
    got = [e.poll().eps for _ in range(3)]  # type: ignore[union-attr]
    assert got == [pytest.approx([0.0, 0.1], abs=1e-15), pytest.approx([0.0, 0.15], abs=1e-15),
                   pytest.approx([0.0, 0.15], abs=1e-15)]
    e.command_joints(["segment_1"], [], [-0.5], [])
    tick = e.poll()
    assert tick is not None and tick.rate == (-0.5, 0.0)
    assert e.stepper.source == "joint_commands"
