"""``planner_lifecycle_node``: the planner as a managed (lifecycle) node.

The same planner as ``planner_node`` (:mod:`robust_planner.ros.planner_node`), driven through the standard
``lifecycle_msgs`` services ``~/change_state``, ``~/get_state``, ``~/get_available_states``,
``~/get_available_transitions`` and ``~/get_transition_graph``, and ``~/transition_event`` published by rcl's
state machine at each step. rclpy's own lifecycle services keep 10 requests, and a burst of callers loses the rest; this node offers
the same services with the deep queue of every other server here (:data:`robust_planner.ros.qos.SERVICE_QOS`),
so every call is answered (and a transition not available from the current state is answered ``success:
false``, where rclpy's handler raises and ends the node):

* **configure**: declares the parameters, loads the model, starts the solve process and queues one plan of
  the configured problem there, so that the model is derived (and its caches warm) before activation;
* **activate**: starts serving: ``~/plan``, ``~/goal``, ``/joint_states`` and the publishers;
* **deactivate**: stops serving (a request in flight still ends);
* **cleanup** / **shutdown**: stop the solve process.

A configuration that is not valid (an unknown model, a bad parameter) fails the configure transition with
the reason in the log, and the node stays unconfigured. ``planner_node`` stays the default executable.
"""
from __future__ import annotations

from typing import Any

from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from .common import run_node
from .planner_node import _Planner
from .qos import SERVICE_QOS

__all__ = ["PlannerLifecycleNode", "main"]


class PlannerLifecycleNode(_Planner, LifecycleNode):
    """The planner node with a managed lifecycle (see the module doc)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("planner_node", enable_communication_interface=False, **kwargs)
        self._entities: list[Any] = []
        self._lifecycle_interface()

    def _lifecycle_interface(self) -> None:
        """The lifecycle services: rclpy's handlers, deep request queues (``~/transition_event`` stays rcl's)."""
        # rclpy's handlers are name-mangled privates of its mixin; the services are the standard ones
        handlers = {name: getattr(self, f"_LifecycleNodeMixin__on_{name}") for name in (
            "get_state", "get_available_states", "get_available_transitions", "get_transition_graph")}
        self._change_state_handler = getattr(self, "_LifecycleNodeMixin__on_change_state")
        self.create_service(ChangeState, "~/change_state", self._on_change_state, qos_profile=SERVICE_QOS)
        self.create_service(GetState, "~/get_state", handlers["get_state"], qos_profile=SERVICE_QOS)
        self.create_service(GetAvailableStates, "~/get_available_states", handlers["get_available_states"],
                            qos_profile=SERVICE_QOS)
        for name in ("get_available_transitions", "get_transition_graph"):
            self.create_service(GetAvailableTransitions, f"~/{name}", handlers[name], qos_profile=SERVICE_QOS)

    def _on_change_state(self, req: ChangeState.Request, resp: ChangeState.Response) -> ChangeState.Response:
        """rclpy's transition (its state machine publishes ``~/transition_event`` for each step).

        A transition not available from the current state is answered ``success: false`` (rclpy's handler
        raises there, and the exception would end the node's spin).
        """
        state = self._state_machine.current_state[1]
        try:
            return self._change_state_handler(req, resp)
        except _rclpy.RCLError as exc:
            self.get_logger().warning(f"~/change_state: transition {req.transition.id} {req.transition.label!r} "
                                      f"refused in state {state}: {' '.join(str(exc).split())}")
            resp.success = False
            return resp

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._configure()
        except SystemExit as exc:
            self.get_logger().error(f"configure failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        self._warm_up_queued()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._open()
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close()
        self.get_logger().info("inactive: not serving")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close()
        self._stop_worker()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close()
        self._stop_worker()
        return TransitionCallbackReturn.SUCCESS

    def destroy_node(self) -> None:
        """Stop the solve process first: a node stopped mid-solve exits at once."""
        self._stop_worker()
        super().destroy_node()


def main(argv: list[str] | None = None) -> None:
    run_node(PlannerLifecycleNode, argv)


if __name__ == "__main__":
    main()
