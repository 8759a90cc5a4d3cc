"""``planner_lifecycle_node``: the planner as a managed (lifecycle) node.

The same planner as ``planner_node`` (:mod:`robust_planner.ros.planner_node`), driven through the standard
``lifecycle_msgs`` services ``~/change_state``, ``~/get_state`` and ``~/get_available_transitions``:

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

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from .common import run_node
from .planner_node import _Planner

__all__ = ["PlannerLifecycleNode", "main"]


class PlannerLifecycleNode(_Planner, LifecycleNode):
    """The planner node with a managed lifecycle (see the module doc)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("planner_node", **kwargs)
        self._entities: list[Any] = []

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
