"""``crawler_gait``: plays a gait on ``actuation/eps_rate``, open or closed loop.

With ``use_sim_time`` it answers every ``/clock`` message with the rate for the tick that
follows (the lock-step handshake of ``crawler_sim``), so phase switches land on ticks and the
run is exact; on wall time it publishes at ``command_rate`` Hz. A finite gait (``periods``
> 0) ends the run: its last answer is zero rates, then it exits 0 with a one-line summary.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Sequence
from typing import Unpack

from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from .. import dialect, timebase
from ..control import CalibratedGait
from ..control.gait import GaitPlan, known_segments, plan_if_known
from ..model import ModelError
from ..parameters import Values
from ..tables import GAIT
from . import qos
from .runner import NodeOptions, declare, ros_duration, run_node, watch

#: Longest wait for the simulator to take the last command before exiting.
ACK_TIMEOUT_S = 2.0
#: Longest hold of the first answer until the simulator's subscription has matched.
FIRST_ANSWER_WAIT_S = 5.0


class CrawlerGaitNode(Node):
    """The gait controller; see ``crawler_gait --help``."""

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__("crawler_gait", **kwargs)
        self.values = declare(self, GAIT)
        # N from segments, the gait file or the closed loop, checked at once; else learnt
        # from the crawler (and checked then)
        self.plan: GaitPlan | None = plan_if_known(self.values)
        self.segments: int | None = self.plan.segments if self.plan is not None else None
        self.pub = self.create_publisher(Float64MultiArray, dialect.EPS_RATE, qos.COMMANDS)
        self.pub_phase = self.create_publisher(String, "gait/phase", qos.STATE)
        self.start_ns: int | None = None
        self.last_label = ""
        self.finished = False
        self.done = threading.Event()  # run_node exits once it is set
        self.exit_code = 0
        self.end_ns = 0
        self.commands = 0
        self.tension: dict[int, tuple[float, ...]] = {}  # stamp -> tension, closed loop
        self.pending_clock: int | None = None
        self.held: int | None = None  # the first answer's time, while it waits (_may_start)
        self.held_since = 0.0
        self.hold_timer: Timer | None = None
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.create_subscription(JointState, dialect.SEGMENTS, self._on_state, qos.STATE)
        # latched: N is known as soon as the simulator is matched, so the first clock
        # (t = 0, before any state reached us) is answered at once
        self.create_subscription(String, dialect.MODEL, self._on_model, qos.LATCHED)
        if self.sim_time:
            self.create_subscription(Clock, "/clock", self._on_clock, qos.CLOCK)
        else:
            self.create_timer(1.0 / self.values.number("command_rate"), self._on_timer)
        watch(self, GAIT, self._validate, self._apply)
        self.get_logger().info(
            f"crawler_gait: {self.values['gait']}"
            f"{' (closed loop)' if self.values['closed_loop'] else ''}, "
            f"{'answering /clock' if self.sim_time else 'on wall time'}")

    # -- configuration ------------------------------------------------------------------

    def _validate(self, values: Values) -> tuple[Values, GaitPlan | None]:
        n = self.segments or known_segments(values)
        return values, None if n is None else GaitPlan(values, n)

    def _apply(self, checked: tuple[Values, GaitPlan | None]) -> None:
        self.values, plan = checked
        if plan is not None:  # restarts the gait at the next clock
            self.plan, self.segments = plan, plan.segments
        self.start_ns = None
        self.finished = False

    # -- inputs ---------------------------------------------------------------------------

    def _learn_segments(self, n: int) -> None:
        """The crawler's N, from the first state or model message; answers a clock that
        came before it (open loop: the closed loop waits for the state at that time)."""
        high = GAIT["segments"].high  # the table's bound on N
        if self.segments is not None or high is None or not 1 <= n <= high:
            return
        try:
            self.plan = GaitPlan(self.values, n)
        except ModelError as e:  # the checks that waited for N
            print(f"[FATAL] crawler_gait: invalid parameters for a crawler of {n} segments: "
                  f"{e}", file=sys.stderr, flush=True)
            self.exit_code = 2
            self.done.set()
            return
        self.segments = n
        self.get_logger().info(f"crawler has {n} segments")
        if self.pending_clock is not None and self.plan.closed is None:
            self._answer(self.pending_clock)

    def _on_model(self, msg: String) -> None:
        try:
            stiffness = dialect.parse_model(msg.data).get("stiffness")
        except dialect.DialectError as e:
            self.get_logger().warn(f"ignored {dialect.MODEL}: {e}")
            return
        if isinstance(stiffness, list):
            self._learn_segments(len(stiffness))

    def _on_state(self, msg: JointState) -> None:
        self._learn_segments(len(msg.name))
        if self.plan is not None and self.plan.closed is not None:
            ns = timebase.stamp_ns(msg.header.stamp)
            self.tension[ns] = tuple(msg.effort)
            if len(self.tension) > 64:
                for old in sorted(self.tension)[:-32]:
                    del self.tension[old]
            if self.pending_clock == ns:
                self._answer(ns)

    def _on_clock(self, msg: Clock) -> None:
        ns = timebase.stamp_ns(msg.clock)
        if self.finished:
            if ns > self.end_ns:
                self._end()  # the simulator ticked with our last command
            return
        plan = self.plan
        if plan is None or (plan.closed is not None and ns not in self.tension):
            self.pending_clock = ns  # answer once N (closed loop: the state then) is known
            return
        self._answer(ns)

    def _on_timer(self) -> None:
        self._answer(self.get_clock().now().nanoseconds)

    # -- output ---------------------------------------------------------------------------

    def _answer(self, now_ns: int) -> None:
        self.pending_clock = None
        plan = self.plan
        if plan is None or self.finished or self.segments is None or self.done.is_set():
            return
        if self.start_ns is None:
            if not self._may_start(now_ns):
                return  # held: _release answers it
            self.start_ns = now_ns
        if plan.closed is not None:
            rate, label = self._closed_loop_rate(plan.closed, plan.table.periods, now_ns)
        else:
            at = plan.table.at(now_ns - self.start_ns)
            if at is None:
                rate, label = (0.0,) * self.segments, "finished"
            else:
                rate, label = at.rate, f"period={at.period} phase={at.phase}"
        self.pub.publish(Float64MultiArray(data=list(rate)))
        self.commands += 1
        if label != self.last_label:
            self.last_label = label
            self.pub_phase.publish(String(data=f"gait={self.values['gait']} {label}"))
        if label == "finished":
            self._finish(now_ns)

    def _may_start(self, now_ns: int) -> bool:
        """The first answer would be lost before the simulator's subscription matches: it
        is held (the newest time wins) and a 10 ms timer re-checks, never blocking the
        executor, for at most FIRST_ANSWER_WAIT_S."""
        if self.pub.get_subscription_count() > 0 or (
                self.hold_timer is not None
                and time.monotonic() - self.held_since >= FIRST_ANSWER_WAIT_S):
            return True
        if self.hold_timer is None:
            self.held_since = time.monotonic()
            self.hold_timer = self.create_timer(0.01, self._release, clock=_steady())
        self.held = now_ns
        return False

    def _release(self) -> None:
        held, self.held = self.held, None
        if held is not None and self.start_ns is None:
            self._answer(held)  # held again if the simulator is still not matched
        if self.held is None and self.hold_timer is not None:
            self.destroy_timer(self.hold_timer)
            self.hold_timer = None

    def _finish(self, now_ns: int) -> None:
        """The last command (zero rates) is out: end once it has arrived.

        In lock-step the next /clock proves that the simulator took it (``_on_clock``);
        on wall time, or if no clock comes, a bounded wait for the acknowledgements.
        """
        self.finished = True
        self.end_ns = now_ns
        if self.sim_time:
            self.create_timer(ACK_TIMEOUT_S, self._end, clock=_steady())
        else:
            self.pub.wait_for_all_acked(ros_duration(ACK_TIMEOUT_S / 4))
            self._end()

    def _end(self) -> None:
        if self.done.is_set():
            return
        # the simulator sees its controller go at once (not when the process is gone)
        self.destroy_publisher(self.pub)
        now_ns = self.end_ns
        plan = self.plan
        periods = plan.table.periods if plan is not None else 0
        elapsed = timebase.seconds(now_ns - (now_ns if self.start_ns is None else self.start_ns))
        print(f"[crawler_gait] {self.values['gait']}: {periods} period(s) played in "
              f"{elapsed:.9g} s ({'sim' if self.sim_time else 'wall'} time), "
              f"{self.commands} commands; finished, rates zero", flush=True)
        self.done.set()

    def unfinished(self) -> str:
        """What a stop signal cut short (run_node's question): a finite gait before its end;
        nothing for an endless one (periods 0), which a signal ends normally."""
        periods = self.values.integer("periods")
        if self.finished or not periods:
            return ""
        where = f"at {self.last_label}" if self.last_label else "before its first command"
        return (f"{self.values['gait']} ({periods} period(s)) cut short {where}, "
                f"{self.commands} commands")

    def _closed_loop_rate(self, closed: CalibratedGait, periods: int,
                          now_ns: int) -> tuple[tuple[float, ...], str]:
        if periods and closed.period >= periods:
            return (0.0,) * closed.n, "finished"
        tension = self.tension.get(now_ns)
        if tension is None:  # wall time: the newest state
            tension = self.tension[max(self.tension)] if self.tension else (0.0,) * closed.n
        dt = self._tick_s(now_ns) if self.sim_time else \
            1.0 / self.values.number("command_rate")
        rate = closed.rate(tension, dt)
        return rate, f"period={closed.period} phase={closed.phase} leg={closed.leg + 1}"

    def _tick_s(self, now_ns: int) -> float:
        """The simulator's tick, from the spacing of the states received (lock-step)."""
        stamps = sorted(s for s in self.tension if s <= now_ns)
        if len(stamps) >= 2:
            return timebase.seconds(stamps[-1] - stamps[-2])
        return 0.01




def _steady() -> RclClock:
    return RclClock(clock_type=ClockType.STEADY_TIME)


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``crawler_gait`` (``args``: the whole command line)."""
    return run_node(CrawlerGaitNode, args, table=GAIT)


if __name__ == "__main__":
    raise SystemExit(main())
