"""The typed interfaces of the planner: service ``~/plan_motion`` (PlanMotion) and action ``~/move`` (Move).

Both come from the ``robust_planner_interfaces`` package (``msg_docs/interface_PlanMotion.md``,
``msg_docs/interface_Move.md``). A request becomes a :class:`~robust_planner.files.config.PlannerConfig` of its
own (:func:`request_config`): the node's configuration with what the request sets, never a parameter change,
so concurrent clients each get their own plan. It then waits in the node's one queue (``queue_depth``, the busy
rule of ``~/plan``).

``~/move`` plans, publishes, and follows the execution on ``/joint_states`` (:class:`~robust_planner.analysis.
monitor.MoveMonitor`): feedback with the time into the move and each joint's tracking error; a result with the
plan's figures and the residual vibration over the settle window, the plant's own report of the plan
(``plant_node: residual vibration`` on ``/diagnostics``) when it comes, else measured here. One move at a
time: a goal sent while one runs is rejected. Cancel publishes a stopping plan that starts :data:`STOP_LEAD` s
later, on the move's planned state of that instant, and ends at rest at its actuated positions in the shortest
time under the effort limit (the config's, else the peak effort of the move being stopped); the result says so.

Where the interface package is not installed the node runs without them and says so once (:func:`available`).
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Sequence

from ..analysis.monitor import MoveMonitor
from ..bag.keys import KEY_PLAN_ID, RESIDUAL_STATUS
from ..dynamics.rest import rest_goal
from ..errors import PlanInputError, PlannerError
from ..files.config import PlannerConfig
from .qos import SERVICE_QOS

if TYPE_CHECKING:
    from .planner_node import PlanAnswer, _Planner

__all__ = ["available", "request_config", "TypedInterfaces", "MAX_POSITION", "DEFAULT_SETTLE"]

try:
    from robust_planner_interfaces.action import Move
    from robust_planner_interfaces.srv import PlanMotion
    _MISSING = ""
except ImportError as exc:  # the package is not built or not on the path: the node runs without it
    Move = PlanMotion = None
    _MISSING = f"{type(exc).__name__}: {exc}"

MAX_POSITION = 1e6
"""(rad or m) Largest |position| a typed request may give."""
MAX_ROBUST_TEXT = 1000
"""Longest ``robust_parameters`` text (characters)."""
DEFAULT_SETTLE = 10.0
"""(s) The settle window of a Move goal that gives none (the plant_node's default ``settle_time``)."""
REPORT_WAIT = 3.0
"""(s) How long after its settle window a move waits for the plant's own report."""
FOLLOW_MARGIN = 10.0
"""(s) A move without the measurements to reach the end of its settle window by then gives up."""
MOVE_LEAD = 0.5
"""(s) A move planned from the measured state starts this long after the measurement (its trajectory stamped
for that instant, the state predicted to it: the node's ``start_delay`` when that is set): the move's time
base is then exact, as a canceled move's stop needs."""
STOP_LEAD = 1.0
"""(s) A canceled move's stop starts this long after the cancel (its solve must fit in it), on the move's
planned state of that instant; a solve that took longer is planned again from later on the move."""
STOP_TRIES = 3
"""Stop plans tried before a cancel gives up stopping (the move then goes on to its end)."""
STOP_MARGIN = 0.05
"""(s) A stop is published only when the latest measurement is at least this far ahead of its start."""
FEEDBACK_PERIOD = 0.05
"""(s) Least time between two feedback messages of a move."""
_told = False


def available() -> str:
    """"" when the typed interfaces are importable, else why not."""
    return _MISSING


def _named(what: str, names: Sequence[str], values: Sequence[float], joints: Sequence[str],
           base: Sequence[float], motors: tuple[Sequence[str], Sequence[float]] | None = None) -> list[float]:
    """``base`` (one value per joint of ``joints``, or one for all) with the named joints' values; PlanInputError
    names the fault. ``motors``: (the actuated joints' names, their values) when the config gives positions for
    the actuated joints only (the others where the model rests): a request that names only actuated joints keeps
    that form, so the others rest where the model puts them at the new positions (an arm under gravity)."""
    names, values = list(names), [float(v) for v in values]
    if len(names) != len(values):
        raise PlanInputError(f"{what}: {len(names)} names and {len(values)} positions; expected one position per name")
    unknown = [n for n in names if n not in joints]
    if unknown:
        raise PlanInputError(f"{what}: unknown joint(s) {', '.join(repr(n[:60]) for n in unknown[:5])} "
                             f"(joints: {', '.join(joints)})")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise PlanInputError(f"{what}: joint(s) {', '.join(twice)} named more than once")
    bad = [(n, v) for n, v in zip(names, values) if not (math.isfinite(v) and abs(v) <= MAX_POSITION)]
    if bad:
        raise PlanInputError(f"{what}: position of {bad[0][0]} must be finite and within ±{MAX_POSITION:g}, "
                             f"got {bad[0][1]!r}")
    given = dict(zip(names, values))
    if motors is not None and set(given) <= set(motors[0]):
        return [given.get(n, b) for n, b in zip(*motors)]
    base = list(base) * len(joints) if len(base) == 1 else list(base)  # one value in a config: every joint's
    return [given.get(n, b) for n, b in zip(joints, base)]


def _bases(cfg: PlannerConfig, positions: Sequence[float], state: Sequence[float]
           ) -> tuple[list[float], tuple[list[str], list[float]] | None]:
    """What :func:`_named` starts from: the config's positions of every joint (``state``, the rest they name, when
    the config gives the actuated joints only), and those actuated positions (None for another form)."""
    model, joints = cfg.model, list(cfg.joint_names)
    actuated = [n for n, j in zip(joints, model.joints) if j.actuated]
    if len(positions) == len(actuated) < len(joints) and len(positions) > 1:
        return ([float(state[model.state_index(j.position)]) for j in model.joints],
                (actuated, [float(v) for v in positions]))
    return list(positions), None


def request_config(cfg: PlannerConfig, goal: tuple[Sequence[str], Sequence[float]],
                   start: tuple[Sequence[str], Sequence[float]], duration: float, robust: str,
                   effort_limit: float) -> tuple[PlannerConfig, bool]:
    """The configuration of one typed request, and whether it starts from the measured state.

    ``goal`` and ``start`` are (names, positions) of the joints they set (empty: the node's goal; the node's
    start rule); ``duration`` (s) 0 is ``auto``, NaN the node's; ``robust`` "" keeps the node's terms and "none" plans
    nominal; ``effort_limit`` NaN keeps the node's, 0 is none. Raises :class:`PlanInputError` (one line).
    """
    joints = list(cfg.joint_names)
    changes: dict[str, Any] = {}
    if len(goal[0]) or len(goal[1]):
        changes["goal_positions"] = _named("goal", *goal, joints, *_bases(cfg, cfg.goal_positions, cfg.goal_state))
    measured = cfg.start_from == "measured"
    if len(start[0]) or len(start[1]):
        changes["start_positions"] = _named("start", *start, joints,
                                            *_bases(cfg, cfg.start_positions, cfg.start_state))
        changes["start_from"], measured = "parameter", False
    duration = float(duration)
    if not math.isnan(duration):
        if not (math.isfinite(duration) and duration >= 0):
            raise PlanInputError(f"duration must be >= 0 s (0: the shortest under the limits) or NaN (the node's), "
                                 f"got {duration!r}")
        changes["duration"] = "auto" if duration == 0 else duration
    if len(robust) > MAX_ROBUST_TEXT:
        raise PlanInputError(f"robust_parameters must be at most {MAX_ROBUST_TEXT} characters, got {len(robust)}")
    if robust.strip():
        changes["robust_parameters"] = "" if robust.strip() == "none" else robust.strip()
    effort_limit = float(effort_limit)
    if not math.isnan(effort_limit):
        if not (math.isfinite(effort_limit) and effort_limit >= 0):
            raise PlanInputError(f"effort_limit must be >= 0 (0: none) or NaN (the node's), got {effort_limit!r}")
        changes["effort_limit"] = effort_limit
    try:
        new = cfg.with_(**changes)
    except PlannerError as exc:
        raise PlanInputError(str(exc).removeprefix(f"{cfg.source}: ")) from None
    if new.duration is None and new.limit is None:
        raise PlanInputError("duration 0 (the shortest under the limits) needs an effort limit > 0 (effort_limit, "
                             "the node's effort_limit, or max_effort in its joint limits)")
    return new, measured


def _figures(target: Any, answer: "PlanAnswer") -> None:
    """The plan's figures into a PlanMotion response or a Move result (NaN where there is no plan)."""
    outcome = answer.reply.outcome if answer.reply is not None else None
    figures = outcome.figures if outcome is not None and outcome.success else {}
    target.duration = float(outcome.duration) if outcome is not None and figures else math.nan
    for name in ("cost", "peak_effort", "goal_error", "worst_energy", "solve_time"):
        setattr(target, name, float(figures.get(name, math.nan)))
    target.success, target.status, target.message, target.plan_id = (
        answer.success, answer.status, answer.message[:4000], answer.plan_id)


@dataclass
class _Following:
    """The move being followed: its monitor, plan id, goal handle, and the plant's report once it comes."""

    monitor: MoveMonitor
    plan_id: str
    handle: Any
    report: tuple[list[float], float] | None = None
    fed_at: float = 0.0


class TypedInterfaces:
    """``~/plan_motion`` and ``~/move`` of one planner node (see the module); :meth:`open` and :meth:`close`
    follow the node's own (a lifecycle node activates and deactivates them)."""

    def __init__(self, node: "_Planner") -> None:
        self.node = node
        self.entities: list[Any] = []
        self._lock = threading.Lock()
        self._moving = False
        self._following: _Following | None = None
        self._latest: Any = None  # the latest /joint_states message

    def open(self, group: Any) -> bool:
        """Create the service and the action server in callback group ``group``; False (said once) without
        the interface package."""
        global _told
        if PlanMotion is None:
            if not _told:
                self.node.get_logger().warning(f"typed interfaces off (~/plan_motion, ~/move): robust_planner_interfaces "
                                               f"is not importable ({_MISSING}); run robust-planner build-interfaces")
                _told = True
            return False
        from rclpy.action import ActionServer
        from diagnostic_msgs.msg import DiagnosticArray

        node = self.node
        self.entities = [
            node.create_service(PlanMotion, "~/plan_motion", self._on_plan_motion, qos_profile=SERVICE_QOS,
                                callback_group=group),
            ActionServer(node, Move, "~/move", execute_callback=self._execute,
                         goal_callback=self._on_goal, cancel_callback=self._on_cancel, callback_group=group,
                         goal_service_qos_profile=SERVICE_QOS, result_service_qos_profile=SERVICE_QOS,
                         cancel_service_qos_profile=SERVICE_QOS),
            node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)]
        return True

    def close(self) -> None:
        """Destroy the service, the action server and the subscription."""
        from rclpy.action import ActionServer
        from rclpy.service import Service

        for entity in self.entities:
            if isinstance(entity, ActionServer):
                entity.destroy()
            elif isinstance(entity, Service):
                self.node.destroy_service(entity)
            else:
                self.node.destroy_subscription(entity)
        self.entities = []

    # --- ~/plan_motion ------------------------------------------------------------------------------
    async def _on_plan_motion(self, request: Any, response: Any) -> Any:
        from .planner_node import STATUS_REJECTED, PlanAnswer

        node = self.node
        try:
            cfg, measured = request_config(node._config, (request.goal.name, request.goal.position),
                                           (request.start.name, request.start.position), request.duration,
                                           request.robust_parameters, request.effort_limit)
        except PlanInputError as exc:
            answer = PlanAnswer(False, STATUS_REJECTED, f"plan refused: {exc}")
        else:
            answer = await node._plan_async(cfg, measured, publish=bool(request.publish))
        _figures(response, answer)
        if answer.trajectory is not None:
            response.trajectory = answer.trajectory
        node._log(answer.success, f"~/plan_motion: {answer.message}")
        return response

    # --- ~/move -------------------------------------------------------------------------------------
    def _on_goal(self, goal_request: Any) -> Any:
        from rclpy.action import GoalResponse

        with self._lock:
            if self._moving:
                self.node.get_logger().warning("~/move: goal rejected, a move is running (cancel it first)")
                return GoalResponse.REJECT
            self._moving = True
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle: Any) -> Any:
        from rclpy.action import CancelResponse

        return CancelResponse.ACCEPT

    def on_joint_states(self, msg: Any) -> None:
        """A measurement (the node's ``/joint_states`` callback): feeds the move being followed."""
        self._latest = msg
        f = self._following
        if f is None:
            return
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        fed = f.monitor.feed(stamp, msg.name, msg.position, msg.velocity)
        now = time.monotonic()
        if fed is None or now - f.fed_at < FEEDBACK_PERIOD:
            return
        f.fed_at = now
        feedback = Move.Feedback(time=float(fed[0]), joint_names=list(f.monitor.joint_names),
                                 tracking_error=[float(e) for e in fed[1]])
        f.handle.publish_feedback(feedback)

    def _on_diagnostics(self, msg: Any) -> None:
        f = self._following
        if f is None:
            return
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if st.name != RESIDUAL_STATUS or values.get(KEY_PLAN_ID) != f.plan_id:
                continue
            try:
                p2p = [float(values[f"peak_to_peak.{n}"]) for n in f.monitor.joint_names]
                f.report = (p2p, float(values["residual_energy"]))
            except (KeyError, ValueError):  # a plant with other joint names: measured here instead
                pass

    async def _sleep(self, seconds: float) -> None:
        """Yield to the executor for ``seconds`` (a one-shot timer completes the awaited future)."""
        from rclpy.task import Future

        fut: Future = Future()
        timer = self.node.create_timer(seconds, lambda: fut.done() or fut.set_result(True))
        try:
            await fut
        finally:
            self.node.destroy_timer(timer)

    async def _execute(self, goal_handle: Any) -> Any:
        from .planner_node import STATUS_REJECTED, PlanAnswer

        node, req = self.node, goal_handle.request
        result = Move.Result()
        try:
            try:
                settle = _settle(req.settle_time)
                cfg, measured = request_config(node._config, (req.goal.name, req.goal.position), ([], []),
                                               req.duration, req.robust_parameters, req.effort_limit)
            except PlanInputError as exc:
                answer = PlanAnswer(False, STATUS_REJECTED, f"plan refused: {exc}")
            else:
                if measured and cfg.start_delay == 0:  # stamped to start MOVE_LEAD s after the measurement
                    cfg = cfg.with_(start_delay=MOVE_LEAD)
                answer = await node._plan_async(cfg, measured)
            _figures(result, answer)
            if not answer.success:
                goal_handle.abort()
                return result
            await self._follow(goal_handle, cfg, answer, settle, result)
            return result
        finally:
            self._following = None
            with self._lock:
                self._moving = False
            node._log(result.success, f"~/move: {result.message}")

    async def _follow(self, goal_handle: Any, cfg: PlannerConfig, answer: "PlanAnswer", settle: float,
                      result: Any) -> None:
        """Follow the published plan to the end of its settle window (or stop it on cancel); fill ``result``."""
        done = await self._watch(goal_handle, cfg, answer, settle, result, cancellable=True)
        if done == "canceled":
            assert self._following is not None  # the move being canceled
            stop = await self._stop(cfg, answer, self._following.monitor)
            result.stopped, result.stop_message = stop.success, stop.message[:4000]
            if stop.success:
                await self._watch(goal_handle, cfg, stop, settle, result, cancellable=False)
            result.success = False
            result.message = ("canceled: " + ("stopped by plan " + stop.plan_id if stop.success
                                              else "the stop could not be planned, the move went on") + "; "
                              + result.message)
            goal_handle.canceled()
        elif done == "done":
            goal_handle.succeed()
        else:
            result.success = False
            goal_handle.abort()

    async def _watch(self, goal_handle: Any, cfg: PlannerConfig, answer: "PlanAnswer", settle: float,
                     result: Any, cancellable: bool) -> str:
        """Feed the monitor of ``answer``'s plan until its settle window ends ("done"), a cancel ("canceled") or
        the measurements stop ("lost"); the residual goes into ``result``."""
        samples = answer.reply.outcome.samples  # type: ignore[union-attr]  # a successful answer has one
        # on the measurements' clock (wall or simulated): the last measurement before the plan was published
        latest = self._latest
        published = -math.inf if latest is None else latest.header.stamp.sec + latest.header.stamp.nanosec * 1e-9
        stamp = answer.reply.stamp_ns * 1e-9 if answer.reply is not None and answer.reply.stamp_ns else None
        if stamp is not None and stamp <= published:  # published too late for its stamp: started on receipt
            stamp = None
        monitor = MoveMonitor(cfg.model, cfg.parameters, list(cfg.joint_names), samples.t, samples.positions,
                              float(samples.t[-1]), settle, published, stamp)
        self._following = f = _Following(monitor, answer.plan_id, goal_handle)
        deadline = time.monotonic() + monitor.tf + settle + FOLLOW_MARGIN
        while not monitor.done:
            if cancellable and goal_handle.is_cancel_requested:
                return "canceled"
            if time.monotonic() > deadline:
                result.message = (f"{result.message}; lost: no {cfg.joint_states_topic} to the end of the settle "
                                  f"window within {monitor.tf + settle + FOLLOW_MARGIN:g} s")
                return "lost"
            await self._sleep(0.02)
        until = time.monotonic() + REPORT_WAIT
        while f.report is None and time.monotonic() < until:
            await self._sleep(0.05)
        result.joint_names = list(monitor.joint_names)
        if f.report is not None:
            result.residual_peak_to_peak, result.residual_energy = f.report
            result.residual_source = "plant /diagnostics"
        else:
            r = monitor.residual()
            result.residual_peak_to_peak, result.residual_energy = list(r.peak_to_peak), r.energy
            result.residual_source = cfg.joint_states_topic
        return "done"

    async def _stop(self, cfg: PlannerConfig, answer: "PlanAnswer", monitor: MoveMonitor) -> "PlanAnswer":
        """Plan and publish the stop of a canceled move: it starts :data:`STOP_LEAD` s from now, at the move's
        planned state then (the trajectory stamped for that instant, the plant waits for it), and ends at rest at
        the planned actuated positions of that instant, in the shortest time under the effort limit (the
        config's, else the move's own peak effort), nominal."""
        from .planner_node import STATUS_FAILED, PlanAnswer

        model, samples = cfg.model, answer.reply.outcome.samples  # type: ignore[union-attr]
        stop: "PlanAnswer" = PlanAnswer(False, STATUS_FAILED, "no stop: the move ends before a stop could start")
        for _ in range(STOP_TRIES):  # a solve that outlasts its lead is planned again, later on the move
            tau = monitor.elapsed + STOP_LEAD
            if monitor.start_stamp is None or tau >= monitor.tf:
                return stop
            try:
                x = monitor.planned_state(tau, samples.velocities)
                actuated = [model.state_index(j.position) for j in model.joints if j.actuated]
                goal = rest_goal(model, [float(x[i]) for i in actuated], cfg.parameters)
                # the config's limit (its joints' max_effort stay in cfg), else the move's own peak
                limit = ((cfg.effort_limit or 0.0) if cfg.limit is not None
                         else float(answer.reply.outcome.figures["peak_effort"]))  # type: ignore[union-attr]
                stop_cfg = cfg.with_(goal_positions=[float(goal[model.state_index(j.position)]) for j in model.joints],
                                     duration="auto", robust_parameters="", effort_limit=limit)
            except (KeyError, PlannerError) as exc:
                return PlanAnswer(False, STATUS_FAILED, f"stop not planned: {type(exc).__name__}: {exc}")
            start = monitor.start_stamp + tau
            stop = await self.node._plan_async(stop_cfg, (x.tolist(), int(round(start * 1e9))), publish=False)
            if not stop.success:
                return stop
            if monitor.start_stamp + monitor.elapsed < start - STOP_MARGIN:  # still ahead of its start: in time
                self.node.publish_answer(stop)
                return replace(stop, message=stop.message.removesuffix("; not published"))
        return PlanAnswer(False, STATUS_FAILED, f"no stop: {STOP_TRIES} stop plans each took longer than their "
                          f"{STOP_LEAD:g} s lead")


def _settle(value: float) -> float:
    value = float(value)
    if value == 0:
        return DEFAULT_SETTLE
    if not (math.isfinite(value) and 0 < value <= 600):
        raise PlanInputError(f"settle_time must be in (0, 600] s (0: {DEFAULT_SETTLE:g} s), got {value!r}")
    return value
