"""The services and actions of ``crawler_sim``: simulation_interfaces, FollowJointTrajectory
and the std_srvs front doors (``~/reset``, ``~/pause``, ``~/step``), all on the same engine
calls (``crawler_ros.sim.Engine``).

They are served by a node of their own, ``<name>_interfaces`` in the simulator's namespace,
spun by a MultiThreadedExecutor in a thread: a call that waits for ticks (StepSimulation
answers when its steps are done, an action runs until its goal ends) waits there, while the
simulator's own executor goes on ticking (in lockstep the ticks run in its callbacks, so a
wait there would hold them up for good). The names are the simulator's (``/crawler_sim/...``).
Every call that changes the run is said on ``state/calls``. This module moves messages only.
"""

from __future__ import annotations

import importlib
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from rclpy.action.server import ActionServer, CancelResponse, GoalResponse, ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger

from .. import dialect, interfaces, timebase
from ..sim import TickResult, control
from ..sim.control import Outcome
from ..sim.goals import INVALID_GOAL, SUCCESSFUL, Feedback, GoalRequest
from . import qos

if TYPE_CHECKING:
    from .sim_node import CrawlerSimNode

#: What each of the interface packages PyPI does not have brings here.
STANDARD = {"simulation_interfaces": "simulation control", "control_msgs":
            "FollowJointTrajectory", "tf2_msgs": "/tf"}
assert set(STANDARD) <= set(interfaces.PACKAGES)
ENABLE = (f"run `{interfaces.ENABLE}` (pip path; then AMENT_PREFIX_PATH=$VIRTUAL_ENV), or "
          "install ros-jazzy-simulation-interfaces ros-jazzy-control-msgs ros-jazzy-tf2-msgs")
#: Longest wait of a call in one go (shutdown and cancels are seen within this).
SLICE = 0.1
#: Threads for calls that wait (steps, goals) beside quick ones.
THREADS = 8


def missing_interfaces() -> list[str]:
    """The standard interface packages that are not there, or cannot be imported."""
    out = interfaces.missing(STANDARD)
    for package in (p for p in STANDARD if p not in out):
        try:
            importlib.import_module(f"{package}.msg")
        except ImportError:
            out.append(package)
    return out


class SimServices:
    """The services and actions of one simulator node (see the module docstring)."""

    def __init__(self, sim: CrawlerSimNode, missing: list[str]) -> None:
        self.sim = sim
        self.node = Node(f"{sim.get_name()}_interfaces", namespace=sim.get_namespace(),
                         use_global_arguments=False, start_parameter_services=False,
                         context=sim.context)
        self.base = sim.get_fully_qualified_name()
        self.group = ReentrantCallbackGroup()
        self.stopping = False
        self.count = 0
        self.goal_handles: dict[str, ServerGoalHandle] = {}  # by goal id
        self.canceled: set[str] = set()
        self._srv(Trigger, dialect.RESET, self._on_reset)
        self._srv(SetBool, dialect.PAUSE, self._on_pause)
        self._srv(Trigger, dialect.STEP, self._on_step)
        self.si: Any = None
        self.cm: Any = None
        if "simulation_interfaces" not in missing:
            self._simulation_interfaces()
        if "control_msgs" not in missing:
            self._follow_joint_trajectory()
        self.executor = MultiThreadedExecutor(num_threads=THREADS, context=sim.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, name="crawler_sim_services",
                                       daemon=True)
        self.thread.start()

    def _name(self, private: str) -> str:
        return self.base + "/" + private.removeprefix("~/")

    def _srv(self, kind: type, name: str, handle: Callable[[Any, Any], Any]) -> None:
        self.node.create_service(kind, self._name(name), handle, callback_group=self.group)

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass
        except Exception:
            if self.sim.context.ok() and not self.stopping:
                raise

    # -- helpers ------------------------------------------------------------------------------

    def _owner(self, what: str) -> str:
        self.count += 1
        return f"{what}#{self.count}"

    def _record(self, call: str, request: dict[str, object], outcome: Outcome,
                status: str = "done") -> None:
        """state/calls (caller holds the lock)."""
        self.sim.out.call(self.sim.engine.node_now_ns(), call, request,
                          {"status": status, "code": outcome.code, "message": outcome.message})

    def _publish_all(self, ticks: list[TickResult]) -> None:
        for tick in ticks:
            self.sim._publish(tick)
        self.sim.lock.notify_all()
        if self.sim.engine.lockstep:
            self.sim._lockstep_go()

    def _run_steps(self, steps: int, owner: str) -> Outcome:
        """Ask for ``steps`` ticks and wait (in slices) until they are done."""
        sim = self.sim
        with sim.lock:
            outcome = sim.engine.begin_steps(steps, owner)
            if not outcome.ok:
                return outcome
            self._publish_all([])
            while owner not in sim.engine.step_outcomes:
                if self.stopping or not sim.context.ok():
                    sim.engine.cancel_steps(owner, "interrupted: shutting down")
                    break
                sim.lock.wait(SLICE)
            return sim.engine.step_outcomes.pop(owner)

    # -- the std_srvs front doors ------------------------------------------------------------

    def _on_reset(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        with self.sim.lock:
            self._publish_all([self.sim.engine.reset(control.STATE_ONLY)])
            self._record("reset", {}, Outcome(control.OK))
        res.success, res.message = True, "back to the initial state"
        self.sim.get_logger().info(
            "reset to the initial state")
        return res

    def _on_pause(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        self.sim.set_paused(bool(req.data))
        with self.sim.lock:
            self._record("pause", {"data": bool(req.data)}, Outcome(control.OK))
        res.success, res.message = True, "paused" if req.data else "running"
        return res

    def _on_step(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        outcome = self._run_steps(1, self._owner("step"))
        with self.sim.lock:
            self._record("step", {}, outcome)
        res.success = outcome.ok
        res.message = "one tick" if outcome.ok else outcome.message
        return res

    # -- simulation_interfaces ----------------------------------------------------------------

    def _simulation_interfaces(self) -> None:
        from simulation_interfaces.action import SimulateSteps
        from simulation_interfaces.srv import (
            GetSimulationState,
            GetSimulatorFeatures,
            ResetSimulation,
            SetSimulationState,
            StepSimulation,
        )

        self.si = SimulateSteps
        self._srv(GetSimulatorFeatures, dialect.GET_SIMULATOR_FEATURES, self._on_features)
        self._srv(GetSimulationState, dialect.GET_SIMULATION_STATE, self._on_get_state)
        self._srv(SetSimulationState, dialect.SET_SIMULATION_STATE, self._on_set_state)
        self._srv(ResetSimulation, dialect.RESET_SIMULATION, self._on_reset_simulation)
        self._srv(StepSimulation, dialect.STEP_SIMULATION, self._on_step_simulation)
        self.steps_server = ActionServer(
            self.node, SimulateSteps, self._name(dialect.SIMULATE_STEPS), self._simulate_steps,
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=self._cancel_steps, callback_group=self.group,
            feedback_pub_qos_profile=qos.FEEDBACK)

    def _on_features(self, _req: Any, res: Any) -> Any:
        cfg = self.sim.engine.config
        res.features.features = control.features(cfg.clock_mode)
        res.features.spawn_formats = []
        res.features.custom_info = (f"crawler_ros crawler_sim: exact crawler, N={cfg.segments}, "
                                    f"clock_mode {cfg.clock_mode}, one step = 1/rate = "
                                    f"{timebase.seconds(cfg.period_ns):.9g} s")
        return res

    def _on_get_state(self, _req: Any, res: Any) -> Any:
        with self.sim.lock:
            res.state.state = int(self.sim.engine.sim_state())
        res.result.result = control.OK
        return res

    def _on_set_state(self, req: Any, res: Any) -> Any:
        sim = self.sim
        with sim.lock:
            outcome, ticks = sim.engine.set_state(int(req.state.state))
            self._publish_all(ticks)
            self._record("set_simulation_state", {"state": int(req.state.state)}, outcome)
            quitting = outcome.ok and sim.engine.quitting
        res.result.result, res.result.error_message = outcome
        if quitting:
            sim.get_logger().info(
                "SetSimulationState QUITTING: the simulator ends")
            # the answer goes out first; then the node ends as on a signal (exit 0)
            threading.Timer(0.5, sim.quit).start()
        return res

    def _on_reset_simulation(self, req: Any, res: Any) -> Any:
        sim = self.sim
        with sim.lock:
            scope = control.reset_scope(int(req.scope), sim.engine.config.clock_mode)
            if isinstance(scope, Outcome):
                outcome = scope
            else:
                self._publish_all([sim.engine.reset(scope)])
                outcome = Outcome(control.OK)
            self._record("reset_simulation", {"scope": int(req.scope)}, outcome)
        res.result.result, res.result.error_message = outcome
        return res

    def _on_step_simulation(self, req: Any, res: Any) -> Any:
        steps = int(req.steps)
        outcome = self._run_steps(steps, self._owner("step_simulation"))
        with self.sim.lock:
            self._record("step_simulation", {"steps": steps}, outcome)
        res.result.result, res.result.error_message = outcome
        return res

    def _simulate_steps(self, gh: ServerGoalHandle) -> Any:
        owner = "simulate_steps/" + bytes(gh.goal_id.uuid).hex()
        steps = int(gh.request.steps)
        self.goal_handles[owner] = gh
        try:
            outcome = self._run_steps(steps, owner)
        finally:
            self.goal_handles.pop(owner, None)
        result = self.si.Result()
        result.result.result, result.result.error_message = outcome
        with self.sim.lock:
            self._record("simulate_steps", {"steps": steps}, outcome,
                         "canceled" if owner in self.canceled else "done")
        self._finish(gh, owner, outcome.ok and owner not in self.canceled)
        return result

    def _cancel_steps(self, gh: ServerGoalHandle) -> CancelResponse:
        owner = "simulate_steps/" + bytes(gh.goal_id.uuid).hex()
        with self.sim.lock:
            stepping = self.sim.engine.stepping
            if stepping is None or stepping[0] != owner:
                return CancelResponse.REJECT  # done already (or not begun: not paused)
            self.sim.engine.cancel_steps(owner)
            self.canceled.add(owner)
            self.sim.lock.notify_all()
        return CancelResponse.ACCEPT

    def _finish(self, gh: ServerGoalHandle, key: str, ok: bool) -> None:
        """End an action goal: canceled (once rclpy has it canceling), succeeded or aborted."""
        if key in self.canceled:
            self.canceled.discard(key)
            deadline = time.monotonic() + 5.0
            while not gh.is_cancel_requested and time.monotonic() < deadline:
                time.sleep(0.005)  # rclpy marks it canceling right after the cancel callback
            if gh.is_cancel_requested:
                gh.canceled()
                return
        if ok:
            gh.succeed()
        else:
            gh.abort()

    def step_feedback(self, owner: str, done: int, total: int) -> None:
        """SimulateSteps feedback after a step (from the tick path)."""
        gh = self.goal_handles.get(owner)
        if gh is not None and self.si is not None:
            gh.publish_feedback(self.si.Feedback(completed_steps=done,
                                                 remaining_steps=total - done))

    # -- FollowJointTrajectory ----------------------------------------------------------------

    def _follow_joint_trajectory(self) -> None:
        from control_msgs.action import FollowJointTrajectory

        self.cm = FollowJointTrajectory
        self.fjt_server = ActionServer(
            self.node, FollowJointTrajectory, self._name(dialect.FOLLOW_JOINT_TRAJECTORY),
            self._follow, goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=self._cancel_goal, callback_group=self.group,
            feedback_pub_qos_profile=qos.FEEDBACK)

    @staticmethod
    def goal_request(goal: Any) -> GoalRequest:
        """The plain values of a FollowJointTrajectory goal."""
        traj = goal.trajectory
        multi = ""
        if goal.multi_dof_trajectory.joint_names or goal.multi_dof_trajectory.points:
            multi = "multi_dof_trajectory"
        elif goal.component_path_tolerance or goal.component_goal_tolerance:
            multi = "component tolerances"
        points = tuple((timebase.stamp_ns(p.time_from_start), list(p.positions),
                        list(p.velocities), list(p.accelerations), list(p.effort))
                       for p in traj.points)

        def tolerances(items: Any) -> tuple[tuple[str, float, float, float], ...]:
            return tuple((str(t.name), float(t.position), float(t.velocity),
                          float(t.acceleration)) for t in items)
        return GoalRequest(tuple(traj.joint_names), points, timebase.stamp_ns(traj.header.stamp),
                           tolerances(goal.path_tolerance), tolerances(goal.goal_tolerance),
                           timebase.stamp_ns(goal.goal_time_tolerance), multi)

    def _follow(self, gh: ServerGoalHandle) -> Any:
        sim = self.sim
        gid = bytes(gh.goal_id.uuid).hex()
        result = self.cm.Result()
        try:
            req = self.goal_request(gh.request)
        except (ValueError, TypeError) as e:
            req = None
            outcome = Outcome(INVALID_GOAL, f"unreadable goal: {e}")
        summary: dict[str, object] = {"goal": gid}
        with sim.lock:
            if req is not None:
                summary.update(joints=list(req.joint_names), points=len(req.points),
                               stamp_ns=req.stamp_ns)
                arrival = None if sim.engine.lockstep else time.time_ns()
                self.goal_handles[gid] = gh
                refused = sim.engine.follow_trajectory(gid, req, arrival)
                sim._log_notices()
                if refused is not None:
                    outcome = refused
                else:
                    self._record("follow_joint_trajectory", summary,
                                 Outcome(SUCCESSFUL, "following"), status="accepted")
                    sim.lock.notify_all()
                    while gid not in sim.engine.goal_outcomes:
                        if self.stopping or not sim.context.ok():
                            sim.engine.cancel_goal(gid)
                            break
                        sim.lock.wait(SLICE)
                    outcome = sim.engine.goal_outcomes.pop(
                        gid, Outcome(INVALID_GOAL, "the simulator is shutting down"))
                self.goal_handles.pop(gid, None)
            self._record("follow_joint_trajectory", summary, outcome,
                         "canceled" if gid in self.canceled else "done")
        result.error_code, result.error_string = outcome
        self._finish(gh, gid, outcome.code == SUCCESSFUL)
        return result

    def _cancel_goal(self, gh: ServerGoalHandle) -> CancelResponse:
        gid = bytes(gh.goal_id.uuid).hex()
        with self.sim.lock:
            arrival = None if self.sim.engine.lockstep else time.time_ns()
            if not self.sim.engine.cancel_goal(gid, arrival):
                return CancelResponse.REJECT
            self.canceled.add(gid)
            self.sim.lock.notify_all()
        return CancelResponse.ACCEPT

    def goal_feedback(self, gid: str, fb: Feedback) -> None:
        """FollowJointTrajectory feedback of a tick (from the tick path)."""
        gh = self.goal_handles.get(gid)
        if gh is None or self.cm is None:
            return
        msg = self.cm.Feedback()
        msg.header.stamp.sec, msg.header.stamp.nanosec = timebase.split_ns(fb.stamp_ns)
        msg.joint_names = dialect.segment_names(len(fb.actual[0]))
        for point, (pos, vel) in ((msg.desired, fb.desired), (msg.actual, fb.actual),
                                  (msg.error, fb.error)):
            point.positions, point.velocities = pos, vel
            sec, nanosec = divmod(fb.time_from_start_ns, 1_000_000_000)
            point.time_from_start.sec, point.time_from_start.nanosec = int(sec), int(nanosec)
        gh.publish_feedback(msg)

    # -- the end ------------------------------------------------------------------------------

    def close(self) -> None:
        """Let waiting calls end, stop spinning, destroy the node."""
        with self.sim.lock:
            self.stopping = True
            self.sim.lock.notify_all()
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=5.0)
        self.node.destroy_node()
