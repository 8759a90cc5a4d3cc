"""``planner_node``: plans on request and publishes the JointTrajectory.

Interfaces (see ``msg_docs/planner_node.md``):

* service ``~/plan`` (std_srvs/Trigger): plan with the current parameters, from the measured state
  (``start_from: measured``, the default) or from ``start_positions``;
* topic ``~/goal`` (sensor_msgs/JointState): plan from the latest ``/joint_states`` to this goal;
* service ``~/plan_motion`` and action ``~/move`` (robust_planner_interfaces, :mod:`~robust_planner.ros.typed`):
  typed requests of their own, with the plan's figures; the move followed to its measured residual vibration;
* topic ``~/joint_trajectory`` (trajectory_msgs/JointTrajectory, reliable, transient_local);
* topic ``~/planned_states`` (trajectory_msgs/JointTrajectory): all joints, for monitoring.

Solves run in a separate process (:class:`~robust_planner.ros.worker.SolveWorker`) with a time and a
memory budget (``solve_timeout``, ``solve_memory_limit``); the executor keeps answering parameter
and other requests, and SIGTERM ends the node at once, also mid-solve (the process is killed).
Requests are served one at a time, first come first served: up to ``queue_depth`` wait their turn,
and one beyond that is rejected at once with ``success = false`` and the message ``busy: ...``.
A measured start is read when the request's turn comes, right before its solve.
"""
from __future__ import annotations

import gc
import queue
from pathlib import Path
import threading
import time
import uuid
from dataclasses import dataclass
from typing import Any, Callable


from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    SetParametersResult,
)
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.publisher import Publisher
from rclpy.service import Service
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from .delivery import ServingNode
from ..files.config import PlannerConfig, from_parameters
from ..files.parameters import CONFIG_KEYS, PLANNER, PLANNER_BY_NAME
from ..errors import PlanInputError, PlannerError
from ..analysis.measured import Measurement, StartRule, measured_start
from .worker import SolveOutcome, SolveWorker, library_outcome
from .common import (declare_model_parameters, declare_table, log_environment, model_base_dir, refused,
    run_node, table_values)
from .messages import samples_to_trajectory
from .qos import SERVICE_QOS
from .typed import TypedInterfaces
from ..bag.keys import KEY_PLAN_ID, PLAN_STATUS, PLAN_TIMING_STATUS
from ..models import get_model, resolve_model_ref

__all__ = ["PlannerNode", "main", "TRAJECTORY_QOS"]

TRAJECTORY_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)


STATUS_PLANNED, STATUS_FAILED, STATUS_REJECTED, STATUS_BUSY = 0, 1, 2, 3
"""The classes of an answer (the command line's exit codes, and busy): PlanMotion's ``STATUS_*``."""


@dataclass(frozen=True)
class PlanAnswer:
    """What one request gets: success, its class, the one-line answer, and the plan when there is one."""

    success: bool
    status: int
    message: str
    reply: "_Reply | None" = None
    plan_id: str = ""
    trajectory: JointTrajectory | None = None
    """The actuated joints' trajectory of the plan (as published on ``~/joint_trajectory``)."""


def _limit_value(limit: Any) -> str:
    """A plan's effort limit as the diagnostics carry it: ``2.5``, ``3,2`` (one bound per effort input), 0: none."""
    if limit is None:
        return "0"
    if isinstance(limit, (tuple, list)):
        return ",".join(f"{float(v):g}" for v in limit)
    return f"{float(limit):g}"


def _ours(name: str) -> bool:
    return name in CONFIG_KEYS or name.startswith("model_parameters.")


class Latest:
    """The latest message of a topic and its receive time (``clock``, s), shared between threads."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._cond = threading.Condition()
        self._value: tuple[Any, float] | None = None
        self._clock = clock

    def put(self, msg: Any) -> None:
        """Keep ``msg`` as the latest, received now, and wake whoever waits for a fresh one."""
        with self._cond:
            self._value = (msg, self._clock())
            self._cond.notify_all()

    def get(self, max_age: float) -> tuple[Any, float] | None:
        """(message, age in s) of the latest message; None if none ever came.

        One older than ``max_age`` waits up to ``max_age`` more for a fresh one (a source or an executor that
        stalled a moment under load) and is returned, stale, if none comes. With none ever received there is no
        wait: nothing suggests one is on its way.
        """
        with self._cond:
            self._cond.wait_for(lambda: self._value is None or self._clock() - self._value[1] <= max_age, max_age)
            if self._value is None:
                return None
            msg, at = self._value
            return msg, self._clock() - at


@dataclass(frozen=True)
class _Reply:
    """What the solve thread hands back for one request: the solve's outcome, or why there is none."""

    outcome: SolveOutcome | None
    """The solve process's answer (a failed plan too); None when the request never reached it."""
    error: str = ""
    """Why there is no outcome: a refused measured start, a solve that raised."""
    from_measured: bool = False
    """The start was the measured state (else ``start_positions``, or a given state)."""
    from_state: bool = False
    """The start was a given state (a stop's)."""
    stamp_ns: int = 0
    """Stamp of the measurement the start was read from (0 without one)."""
    config: PlannerConfig | None = None
    """The configuration solved (for a goal request, the goal taken at its turn); None without an outcome."""
    status: int = STATUS_FAILED
    """Without an outcome: :data:`STATUS_REJECTED` (the request was refused) or :data:`STATUS_FAILED`."""

    @property
    def message(self) -> str:
        """The reason of a failure, or the outcome's summary."""
        if self.outcome is None:
            return self.error
        return self.outcome.message or self.outcome.summary


class _Planner(ServingNode):
    """The planner's behaviour, shared by :class:`PlannerNode` and the lifecycle node
    (:class:`~robust_planner.ros.planner_lifecycle_node.PlannerLifecycleNode`); constructs nothing itself.

    :meth:`_configure` declares the parameters, loads the model and starts the solve process;
    :meth:`_open` starts serving (publishers, ``~/plan``, subscriptions); :meth:`_close` stops serving.
    """

    def _configure(self) -> None:
        """Parameters, model, configuration and the solve process; SystemExit with one line when invalid."""
        if not self.has_parameter("model"):
            declare_table(self, [PLANNER_BY_NAME["model"]])
        model_name = self.get_parameter("model").value
        try:
            self._model_ref = resolve_model_ref(model_name, model_base_dir(self.get_name(), model_name))
            model = get_model(self._model_ref)
        except PlannerError as exc:
            raise SystemExit(f"planner_node: {exc}") from None
        log_environment(self, f"planner for model {model.name}")
        if not self.has_parameter("duration"):
            declare_model_parameters(self, model, "model parameter the plan assumes:")
            declare_table(self, [p for p in PLANNER if p.name != "model"],
                          {"joint_names": [j.name for j in model.joints]})
        self._limits_file = self._resolved("joint_limits_file")
        self._config_names = [p.name for p in PLANNER if not p.node_only] + [
            f"model_parameters.{n}" for n in model.param_names]
        try:
            self._config: PlannerConfig = self._read_config()
        except PlannerError as exc:
            raise SystemExit(f"planner_node: invalid parameters: {exc}") from None
        node_values = table_values(self, [p for p in PLANNER if p.node_only], "planner_node")
        self._library = self._load_library(node_values["library"])
        self._worker = SolveWorker(node_values["solve_memory_limit"])
        self._worker.start()  # loads the numerical core now, not at the first request
        self._pending_config: PlannerConfig | None = None
        if not getattr(self, "_callbacks_added", False):
            # validate a set in on_set, apply it in post-set: a rejected set changes nothing
            self.add_on_set_parameters_callback(self._on_set)
            self.add_post_set_parameters_callback(self._apply)
            self._callbacks_added = True
        self._queue: queue.Queue[Any] = queue.Queue()
        self._waiting = 0  # requests accepted and not yet answered (in the queue or being solved)
        self._waiting_lock = threading.Lock()
        self._latest_goal: PlannerConfig | None = None  # the newest ~/goal not yet taken by a solve
        self._goal_queued = False  # a goal request waits in the queue (it takes _latest_goal at its turn)
        threading.Thread(target=self._serve, name="solve", daemon=True).start()
        self._measured = Latest()  # the latest /joint_states
        self._session = uuid.uuid4().hex[:8]
        self._held: list[float] | None = None  # holding input of the last published plan's goal
        self._plans = 0
        self._entities: list[Any] = []
        self._typed = TypedInterfaces(self)

    def _load_library(self, folder: str) -> Any:
        """The motion library the node answers from (None without one); SystemExit with one line if broken."""
        if not folder:
            return None
        from ..library.lookup import Library

        try:
            lib = Library.load(Path(folder).expanduser(), self._model_ref if self._model_ref.endswith(".py") else None)
        except PlannerError as exc:
            raise SystemExit(f"planner_node: library: {exc}") from None
        self.get_logger().info(f"library {folder}: {lib.count} planned entries; a request that matches one is "
                               "answered from it")
        return lib

    def _open(self) -> None:
        """Start serving: the publishers, ``~/plan`` and the subscriptions."""
        self._traj_pub = self.create_publisher(JointTrajectory, "~/joint_trajectory", TRAJECTORY_QOS)
        self._states_pub = self.create_publisher(JointTrajectory, "~/planned_states", TRAJECTORY_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # The solve awaits in a coroutine; a reentrant group keeps the default (mutually
        # exclusive) group, which serves the parameter services, free meanwhile.
        solving = ReentrantCallbackGroup()
        self._entities = [
            self._traj_pub, self._states_pub, self._diag_pub,
            self.create_service(Trigger, "~/plan", self._on_plan, qos_profile=SERVICE_QOS, callback_group=solving),
            self.create_subscription(JointState, self._config.joint_states_topic, self._on_joint_states, 10),
            # rclpy annotates callbacks as returning None; a coroutine callback is awaited by the executor
            self.create_subscription(JointState, "~/goal", self._on_goal, 10,  # type: ignore[arg-type]
                                     callback_group=solving)]
        self._typed.open(solving)
        cfg = self._config
        self.get_logger().info(f"ready: model {cfg.model.name}, {cfg.robust_terms or 'nominal'}, duration "
                               f"{cfg.duration or 'auto'}")

    def _close(self) -> None:
        """Stop serving: publishers, service and subscriptions destroyed (a request in flight still ends)."""
        for entity in self._entities:
            if isinstance(entity, Publisher):
                self.destroy_publisher(entity)
            elif isinstance(entity, Service):
                self.destroy_service(entity)
            else:
                self.destroy_subscription(entity)
        self._entities = []
        self._typed.close()

    def _warm_up_queued(self) -> None:
        """Queue one solve of the configured plan from ``start_positions``: the model is derived (and its
        caches filled) now, in the solve process; requests that come meanwhile wait their turn."""
        done: Future = Future()
        turn_over = threading.Event()
        turn_over.set()  # nobody publishes this plan: the next request need not wait for it
        t0 = time.monotonic()

        def report(fut: Future) -> None:
            reply: _Reply = fut.result()
            ok = reply.outcome is not None and reply.outcome.success
            self.get_logger().info(f"model derived and solve process warm in {time.monotonic() - t0:.2f} s" if ok
                                   else f"warm-up plan did not succeed ({reply.message}); the model is derived")

        done.add_done_callback(report)
        self._queue.put((self._config.with_(start_from="parameter"), False, done, turn_over))

    def _warm_up_now(self) -> None:
        """Plan the configured request once in the solve process and discard it, so that the first ``~/plan``
        finds the system derived, compiled and loaded, and is as fast as the next ones (before the node
        spins: it blocks; the lifecycle node, configured from its executor, queues it instead)."""
        t0 = time.monotonic()
        try:
            self._worker.solve(self._config.as_parameters(), None, self.get_parameter("solve_timeout").value)
        except PlannerError as exc:
            self.get_logger().warning(f"the warm-up plan failed ({exc}); the first ~/plan prepares its system")
            return
        self.get_logger().info(f"solve process ready: warm-up plan in {time.monotonic() - t0:.2f} s")
        gc.freeze()  # what is loaded by now stays: the collector no longer scans it while answering

    def _stop_worker(self) -> None:
        """Stop the solve process and the solve thread: a node stopped mid-solve exits at once."""
        if hasattr(self, "_worker") and not self._worker.stopped:
            self._worker.stop()
            self._queue.put(None)

    # --- parameters ------------------------------------------------------------
    def _current(self) -> dict[str, Any]:
        values = {p.name: p.value for p in self.get_parameters(self._config_names)}
        values["model"] = self._model_ref  # read-only; a relative file path resolved once at start
        values["joint_limits_file"] = self._limits_file  # read-only too
        return values

    def _resolved(self, name: str) -> str:
        """A read-only file parameter's path, a relative one taken relative to the ``--params-file`` setting it."""
        value = str(self.get_parameter(name).value)
        if not value or Path(value).is_absolute():
            return value
        base = model_base_dir(self.get_name(), value, key=name)
        return str(Path(base) / value) if base else str(Path(value).absolute())

    def _read_config(self, changes: dict[str, Any] | None = None) -> PlannerConfig:
        values = {**self._current(), **(changes or {})}
        return from_parameters(values, "planner_node parameters")

    def _on_set(self, params: list) -> SetParametersResult:
        """Check a set: the node settings against the table, the rest as a whole configuration.

        Nothing is applied here: :meth:`_apply` does it once rclpy has accepted the whole set.
        """
        reason = refused(params, {p.name: p for p in PLANNER if p.node_only})
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        changes = {p.name: p.value for p in params if _ours(p.name)}
        try:
            self._pending_config = self._read_config(changes)
        except PlannerError as exc:
            reason = str(exc).removeprefix("planner_node parameters: ")
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply(self, params: list) -> None:
        """Apply an accepted set: the configuration :meth:`_on_set` validated, and the memory budget."""
        if self._pending_config is not None and any(_ours(p.name) for p in params):
            self._config = self._pending_config
        self._pending_config = None
        for p in params:
            if p.name == "solve_memory_limit":
                self._worker.set_memory(int(p.value))

    # --- planning --------------------------------------------------------------
    def _measured_start(self, cfg: PlannerConfig) -> tuple[list[float], int]:
        """Start state from the latest measurement (shape (n,)) and the trajectory stamp (ns; 0 = on receipt).

        A measurement older than ``max_state_age`` waits up to ``max_state_age`` more for a fresh one (a plant
        or an executor that stalled under load a moment); a source that stays silent is refused.

        Raises :class:`PlanInputError` with the reason when the measurement is missing, stale or incomplete.
        """
        topic = cfg.joint_states_topic
        latest = self._measured.get(cfg.max_state_age)
        if latest is None:
            raise PlanInputError(f"no {topic} received yet to start from (start_from is 'measured'; "
                                 "set start_from:=parameter to plan from start_positions)")
        msg, age = latest
        x = measured_start(cfg.model, cfg.joint_names, Measurement(msg.name, msg.position, msg.velocity, age),
                           cfg.parameters,
                           StartRule(cfg.max_state_age, cfg.start_delay, topic, self._held))
        if cfg.start_delay <= 0:
            return x, 0
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        return x, stamp + int(round(cfg.start_delay * 1e9))

    async def _plan_async(self, cfg: PlannerConfig | None, measured: "bool | tuple[list[float], int]",
                          publish: bool = True) -> PlanAnswer:
        """Queue a request (or refuse it as busy), await its turn and its solve, publish the plan (``publish``).

        ``measured``: start from the measured state (True), from ``start_positions`` (False), or from a given
        state (shape (n,)) with the trajectory's stamp (ns), a tuple (a canceled move's stop).

        One request is solved at a time and up to ``queue_depth`` wait behind it: the one after those is
        refused at once (``busy: ...``). ``cfg`` None stands for the latest ``~/goal`` (:meth:`_on_goal`), taken
        when the request's turn comes.
        """
        depth = self.get_parameter("queue_depth").value
        with self._waiting_lock:
            if self._waiting > depth:  # one solving and ``depth`` waiting: the queue is full
                return PlanAnswer(False, STATUS_BUSY, f"busy: {self._waiting - 1} requests wait behind the one being "
                              f"solved (queue_depth {depth}); this one was rejected, retry later")
            self._waiting += 1
        done: Future = Future()
        turn_over = threading.Event()
        self._queue.put((cfg, measured, done, turn_over))
        try:
            reply: _Reply = await done
            outcome = reply.outcome
            if outcome is None or not outcome.success:
                return PlanAnswer(False, reply.status if outcome is None else STATUS_FAILED, reply.message, reply)
            assert reply.config is not None  # set with every outcome
            cfg = reply.config
            self._plans += 1
            plan_id = f"{self._session}-{self._plans}"
            t0 = time.perf_counter()
            trajectory = self._trajectory(cfg, outcome, reply.stamp_ns, plan_id)
            if publish:
                self._publish(cfg, outcome, reply.stamp_ns, plan_id, trajectory)
                self._held = outcome.holding
            split = {**outcome.timings, "publication": time.perf_counter() - t0}
            if publish:
                self._publish_timing(cfg, plan_id, split)
            origin = ("measured state" if reply.from_measured else "given state" if reply.from_state
                      else "start_positions")
            spent = ", ".join(f"{name} {seconds * 1e3:.1f}" for name, seconds in split.items())
            return PlanAnswer(True, STATUS_PLANNED, f"plan {plan_id} from the {origin}: {outcome.summary}; time split "
                          f"(ms): {spent}" + ("" if publish else "; not published"), reply, plan_id, trajectory)
        except Exception as exc:  # never let one request take the node down
            return PlanAnswer(False, STATUS_FAILED, f"plan failed: {type(exc).__name__}: {exc}")
        finally:
            with self._waiting_lock:
                self._waiting -= 1
            turn_over.set()

    def _serve(self) -> None:
        """The solve thread: one request at a time, in order of arrival, each in the solve process."""
        while True:
            item = self._queue.get()
            if item is None:
                return
            cfg, measured, done, turn_over = item
            if cfg is None:  # the goal request: the latest goal by now, and a later goal queues anew
                with self._waiting_lock:
                    cfg, self._latest_goal, self._goal_queued = self._latest_goal, None, False
            value: _Reply
            try:
                start, stamp_ns = None, 0
                if isinstance(measured, tuple):
                    start, stamp_ns = measured
                elif measured:  # read now, right before the solve: the state may have moved while it waited
                    start, stamp_ns = self._measured_start(cfg)
                hit = (self._library.match(cfg, start, self.get_parameter("library_tolerance").value)
                       if self._library is not None else None)
                outcome = (library_outcome(hit, cfg) if hit is not None else
                           self._worker.solve(cfg.as_parameters(), start, self.get_parameter("solve_timeout").value))
                value = _Reply(outcome, from_measured=measured is True, stamp_ns=stamp_ns, config=cfg,
                               from_state=isinstance(measured, tuple))
            except PlanInputError as exc:
                value = _Reply(None, f"plan refused: {exc}", status=STATUS_REJECTED)
            except PlannerError as exc:
                value = _Reply(None, f"plan failed: {exc}")
            except Exception as exc:  # noqa: BLE001 - reported to the caller, never raised here
                value = _Reply(None, f"plan failed: {type(exc).__name__}: {exc}")
            try:
                assert self.executor is not None  # spinning: the node is in an executor
                self.executor.create_task(done.set_result, value)
            except Exception:  # noqa: BLE001 - the executor is gone: the node is shutting down
                return
            # the next request's measured start must see this plan's goal hold (self._held): wait until the
            # executor has published it (bounded: a lost answer must not stall the queue)
            turn_over.wait(5.0)


    def publish_answer(self, answer: PlanAnswer) -> None:
        """Publish a planned answer that was planned with ``publish`` false (a stop checked for time first)."""
        reply = answer.reply
        assert reply is not None and reply.outcome is not None and reply.config is not None
        assert answer.trajectory is not None
        self._publish(reply.config, reply.outcome, reply.stamp_ns, answer.plan_id, answer.trajectory)
        self._held = reply.outcome.holding

    def _trajectory(self, cfg: PlannerConfig, result: SolveOutcome, stamp_ns: int, plan_id: str) -> JointTrajectory:
        """The actuated joints' JointTrajectory of a plan (what ``~/joint_trajectory`` carries)."""
        actuated = [i for i, j in enumerate(cfg.model.joints) if j.actuated]
        return samples_to_trajectory(result.samples, actuated, cfg.publish_effort, stamp_ns, plan_id)

    def _publish(self, cfg: PlannerConfig, result: SolveOutcome, stamp_ns: int, plan_id: str,
                 trajectory: JointTrajectory) -> None:
        samples = result.samples
        model = cfg.model
        # the plan's description first, so that a recorder has it before the trajectory
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name=PLAN_STATUS, message=result.summary,
                              hardware_id=model.name)
        st.values = [KeyValue(key=k, value=v) for k, v in (
            (KEY_PLAN_ID, plan_id), ("model", model.name), ("robust_parameters", ",".join(result.robust_terms)),
            ("duration", f"{result.duration:.6f}"), ("effort_limit", _limit_value(result.effort_limit)),
            ("stamp_ns", str(stamp_ns)))]
        self._diag_pub.publish(DiagnosticArray(status=[st]))
        self._traj_pub.publish(trajectory)
        self._states_pub.publish(samples_to_trajectory(samples, list(range(len(model.joints))), True, stamp_ns,
                                                       plan_id))

    def _publish_timing(self, cfg: PlannerConfig, plan_id: str, split: dict[str, float]) -> None:
        """Where the plan's time went, on /diagnostics after its trajectory: ``time_<phase>_s`` for derivation,
        compilation, solve, validation (in the solve process), sampling and publication (here)."""
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name=PLAN_TIMING_STATUS, hardware_id=cfg.model.name,
                              message=f"{sum(split.values()) * 1e3:.1f} ms from the request's turn to its publication")
        st.values = [KeyValue(key=KEY_PLAN_ID, value=plan_id)] + [
            KeyValue(key=f"time_{name}_s", value=f"{seconds:.6f}") for name, seconds in split.items()]
        self._diag_pub.publish(DiagnosticArray(status=[st]))

    async def _on_plan(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        cfg = self._config
        answer = await self._plan_async(cfg, cfg.start_from == "measured")
        response.success, response.message = answer.success, answer.message
        self._log(answer.success, f"~/plan: {answer.message}")
        return response

    def _log(self, ok: bool, text: str) -> None:
        # rclpy forbids changing the severity of one call site, so two call sites
        if ok:
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)

    def _on_joint_states(self, msg: JointState) -> None:
        self._measured.put(msg)
        self._typed.on_joint_states(msg)

    async def _on_goal(self, msg: JointState) -> None:
        cfg = self._config
        names = list(cfg.joint_names)
        unknown = [n for n in msg.name if n not in names]
        if unknown or len(msg.name) != len(msg.position) or not msg.name:
            self.get_logger().error(f"~/goal rejected: unknown joint names {unknown} (joints: {names})"
                                    if unknown else "~/goal rejected: needs one position per named joint")
            return
        twice = sorted({n for n in msg.name if list(msg.name).count(n) > 1})
        if twice:
            self.get_logger().error(f"~/goal rejected: joint(s) {', '.join(twice)} named more than once")
            return
        goal = dict(zip(msg.name, msg.position))
        mean = sum(goal.values()) / len(goal)
        try:
            cfg = cfg.with_(goal_positions=[goal.get(n, mean) for n in names])
        except PlannerError as exc:
            self.get_logger().error(f"~/goal rejected: {exc}")
            return
        # latest wins: one goal request at most waits in the queue, and it plans to the latest goal at its turn
        with self._waiting_lock:
            self._latest_goal, queued = cfg, self._goal_queued
            self._goal_queued = True
        if queued:
            return  # the goal request already waiting takes this goal instead of the one before
        answer = await self._plan_async(None, True)
        if answer.status == STATUS_BUSY:
            with self._waiting_lock:
                self._goal_queued = False
        self._log(answer.success, f"~/goal: {answer.message}")


class PlannerNode(_Planner):
    """The planner as a plain node (the default executable ``planner_node``): serves from the start."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("planner_node", **kwargs)
        self._configure()
        self._warm_up_now()  # before ~/plan is offered: the first call is as fast as the next
        self._open()

    def destroy_node(self) -> None:
        """Stop the solve process first: a node stopped mid-solve exits at once."""
        self._stop_worker()
        super().destroy_node()


def main(argv: list[str] | None = None) -> None:
    run_node(PlannerNode, argv)


if __name__ == "__main__":
    main()
