"""Client of the planner node for use without the ros2 CLI.

One node and one executor spinning in a background thread serve every call
(no repeated ``spin_until_future_complete``, which leaks tasks).

    robust-planner call plan [--set NAME=VALUE ...] [--timeout 60]
"""
from __future__ import annotations

import threading
import time
from typing import Any, Callable


import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import ListParameters, SetParametersAtomically
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Trigger

from ..bag.keys import RESIDUAL_STATUS
from .qos import SERVICE_QOS

__all__ = ["PlannerClient", "parameter_msg"]

ACCEPT_WAIT = 5.0
"""(s) How long a move's goal waits for its acceptance before the client asks for its result instead."""
GONE_AFTER = 0.05
"""(s) How long a service may be missing from the graph during a call before the call gives up."""


def parameter_msg(name: str, value: Any) -> Parameter:
    """An rcl_interfaces/Parameter for a Python value (bool, int, float, str, list)."""
    v = ParameterValue()
    if isinstance(value, bool):
        v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        v.type, v.string_value = ParameterType.PARAMETER_STRING, value
    elif isinstance(value, (list, tuple)) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                  for x in value):
        v.type, v.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [float(x) for x in value]
    elif isinstance(value, (list, tuple)) and all(isinstance(x, str) for x in value):
        v.type, v.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, list(value)
    else:
        raise ValueError(f"unsupported parameter value for {name}: {value!r}")
    return Parameter(name=name, value=v)


class PlannerClient:
    """Set planner parameters atomically, call ``~/plan``, collect ``/diagnostics``."""

    def __init__(self, planner: str = "/planner_node", handle_signals: bool = True) -> None:
        """``handle_signals``: rclpy's SIGINT/SIGTERM handlers (when this client inits rclpy); False keeps
        the caller's own handlers (the demo stops its nodes in order on a signal)."""
        self._own_context = not rclpy.ok()
        if self._own_context:
            from rclpy.signals import SignalHandlerOptions

            rclpy.init(signal_handler_options=SignalHandlerOptions.ALL if handle_signals else SignalHandlerOptions.NO)
        self.node = Node("robust_planner_client")
        # deep response histories: every client's reader sees every response of the service, so a shallow one
        # can lose its own when other programs call at the same time (msg_docs/planner_node.md)
        self._plan = self.node.create_client(Trigger, f"{planner}/plan", qos_profile=SERVICE_QOS)
        self._params = self.node.create_client(SetParametersAtomically, f"{planner}/set_parameters_atomically",
                                               qos_profile=SERVICE_QOS)
        self._list = self.node.create_client(ListParameters, f"{planner}/list_parameters", qos_profile=SERVICE_QOS)
        self._planner = planner
        # the typed service's client from the start (when the interface package is there): matched with the
        # server long before the first call, as the other clients (a client made right before its first call
        # can send it before the server has matched it); the action's client on first use
        self._plan_motion: Any = None
        self._move: Any = None
        try:
            from robust_planner_interfaces.srv import PlanMotion

            self._plan_motion = self.node.create_client(PlanMotion, f"{planner}/plan_motion",
                                                        qos_profile=SERVICE_QOS)
        except ImportError:
            pass
        self.reports: list[dict[str, str]] = []
        self._reports_cv = threading.Condition()
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._executor.spin, daemon=True)
        self._thread.start()

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == RESIDUAL_STATUS:
                with self._reports_cv:
                    self.reports.append({kv.key: kv.value for kv in st.values} | {"message": st.message})
                    self._reports_cv.notify_all()

    def _call(self, client: Any, request: Any, timeout: float) -> Any:
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {client.srv_name} not available after {timeout:g} s")
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        deadline, gone_since = time.monotonic() + timeout, None
        while not done.wait(0.05):
            now = time.monotonic()
            if now >= deadline:
                raise TimeoutError(f"no answer from {client.srv_name} within {timeout:g} s")
            if client.service_is_ready():
                gone_since = None
            elif gone_since is None:
                gone_since = now
            elif now - gone_since > GONE_AFTER:  # the server left the graph: it will never answer
                raise TimeoutError(f"{client.srv_name} went away while answering (did the node stop?)")
        return future.result()

    def set_parameters(self, values: dict[str, Any], timeout: float = 10.0) -> tuple[bool, str]:
        req = SetParametersAtomically.Request(parameters=[parameter_msg(k, v) for k, v in values.items()])
        res = self._call(self._params, req, timeout).result
        if not res.successful and "undeclared parameter" in res.reason:  # rclpy's reason names none of them
            declared = set(self._call(self._list, ListParameters.Request(), timeout).result.names)
            unknown = sorted(set(values) - declared)
            known = ", ".join(sorted(n for n in declared if not n.startswith(("qos_overrides", "use_sim_time", "start_type_description"))))
            return False, (f"{self._planner} has no parameter(s) {', '.join(unknown)} "
                           f"(its parameters: {known})")
        return bool(res.successful), res.reason

    def plan(self, timeout: float = 120.0) -> tuple[bool, str]:
        res = self._call(self._plan, Trigger.Request(), timeout)
        return bool(res.success), res.message

    def plan_when_measured(self, timeout: float) -> tuple[bool, str]:
        """``~/plan``, asked again for up to ``timeout`` s while it is refused (a planner that starts from the
        measured state has no fresh /joint_states until it has discovered the plant's publisher, on its own
        schedule); any other answer is final."""
        deadline = time.monotonic() + timeout
        while True:
            ok, message = self.plan(timeout=120.0)
            if ok or not message.startswith("plan refused:") or time.monotonic() > deadline:
                return ok, message
            time.sleep(0.1)

    def plan_motion(self, request: Any, timeout: float = 120.0) -> Any:
        """Call ``~/plan_motion`` (a ``PlanMotion.Request``); the response. ImportError without the interfaces."""
        from robust_planner_interfaces.srv import PlanMotion

        if self._plan_motion is None:
            self._plan_motion = self.node.create_client(PlanMotion, f"{self._planner}/plan_motion",
                                                        qos_profile=SERVICE_QOS)
        return self._call(self._plan_motion, request, timeout)

    def move(self, goal: Any, timeout: float = 300.0, feedback: Callable[[Any], None] | None = None,
             cancel_after: float | None = None) -> tuple[int, Any]:
        """Send a ``Move.Goal`` to ``~/move`` and wait for its result: (the goal's final status, the result).

        ``feedback`` gets each feedback message; ``cancel_after`` (s) cancels the move that long after it was
        accepted. A goal the node rejects gives (0, None). TimeoutError when nothing answers in ``timeout`` s.
        """
        from rclpy.action import ActionClient
        from robust_planner_interfaces.action import Move

        if self._move is None:
            self._move = ActionClient(self.node, Move, f"{self._planner}/move", goal_service_qos_profile=SERVICE_QOS,
                                      result_service_qos_profile=SERVICE_QOS, cancel_service_qos_profile=SERVICE_QOS)
        if not self._move.wait_for_server(timeout_sec=timeout):
            raise TimeoutError(f"action {self._planner}/move not available after {timeout:g} s")
        deadline = time.monotonic() + timeout
        fb = (lambda m: feedback(m.feedback)) if feedback else None
        for _ in range(3):
            handle = self._send_goal(goal, fb, deadline)
            if handle is None or not handle.accepted:
                return 0, None
            result = handle.get_result_async()
            if cancel_after is not None:
                cancel_at = time.monotonic() + cancel_after
                while not result.done() and time.monotonic() < min(cancel_at, deadline):
                    time.sleep(0.01)
                if not result.done():
                    _wait(handle.cancel_goal_async(), deadline, "the cancel's answer")
            done = _wait(result, deadline, "the move's result")
            if int(done.status) != 0:  # 0, STATUS_UNKNOWN: the server never had the goal: send it again
                return int(done.status), done.result
        raise TimeoutError(f"{self._planner}/move never received the goal (sent 3 times)")

    def _send_goal(self, goal: Any, feedback: Callable[[Any], None] | None, deadline: float) -> Any:
        """Send ``goal`` under an id of our own; its goal handle once accepted (or rejected).

        A goal response can be lost: a server that answers before it has matched this client's response
        reader sends it to nobody. Past :data:`ACCEPT_WAIT` s without one, the goal is taken as accepted under
        its id: the result request that follows answers STATUS_UNKNOWN at once if the server never had it."""
        import uuid as uuidlib

        from rclpy.action.client import ClientGoalHandle
        from unique_identifier_msgs.msg import UUID

        goal_id = UUID(uuid=list(uuidlib.uuid4().bytes))
        future = self._move.send_goal_async(goal, feedback_callback=feedback, goal_uuid=goal_id)
        answer_by = min(deadline, time.monotonic() + ACCEPT_WAIT)
        while not future.done() and time.monotonic() < answer_by:
            time.sleep(0.005)
        if future.done():
            return future.result()
        response = self._move._action_type.Impl.SendGoalService.Response(accepted=True)
        return ClientGoalHandle(self._move, goal_id, response)

    def wait_report(self, count: int, timeout: float) -> dict[str, str]:
        """Block until ``count`` residual reports arrived; return the last."""
        with self._reports_cv:
            if not self._reports_cv.wait_for(lambda: len(self.reports) >= count, timeout):
                raise TimeoutError(f"no residual report from the plant within {timeout:g} s")
            return self.reports[count - 1]

    def close(self) -> None:
        """Stop the spinning thread before the node and the context go away."""
        self._executor.shutdown(timeout_sec=2.0)
        self._thread.join(timeout=5.0)
        if self._move is not None:
            self._move.destroy()
        self.node.destroy_node()
        if self._own_context:
            rclpy.try_shutdown()


def _wait(future: Any, deadline: float, what: str) -> Any:
    """``future``'s result once done (the executor thread completes it); TimeoutError past ``deadline``."""
    while not future.done():
        if time.monotonic() >= deadline:
            raise TimeoutError(f"no answer for {what} in time")
        time.sleep(0.005)
    return future.result()


def call_plan(settings: dict[str, Any], timeout: float, out: Callable[[str], None] = print,
              err: Callable[[str], None] | None = None) -> int:
    """Set ``settings`` atomically, call ``~/plan``; the summary goes to ``out``, errors to ``err`` (stderr)."""
    import sys

    err = err or (lambda text: print(text, file=sys.stderr))
    client = PlannerClient()
    try:
        if settings:
            ok, reason = client.set_parameters(settings)
            if not ok:
                err(f"robust-planner: error: parameters rejected: {reason}")
                return 2
        ok, message = client.plan(timeout)
        if ok:
            out(message)
        else:
            err(f"robust-planner: plan failed: {message}")
        return 0 if ok else 1
    finally:
        client.close()
