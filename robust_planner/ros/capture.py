"""What the demo measures itself: the planner's trajectories and ``/joint_states``, as recorded moves.

The demo's identification step (``robust-planner demo``) fits the plant to the moves before it while the
session runs, without reading a bag that is still being written: this node-side capture keeps the same
messages the recorder keeps and turns them into :class:`~robust_planner.analysis.report.RecordedMove` objects, paired
with the plant's residual reports (their ``started_at`` and plan id), as ``report`` pairs them offline.
"""
from __future__ import annotations

import threading
from typing import Any

import numpy as np

from .messages import plan_id_of
from .planner_node import TRAJECTORY_QOS
from ..analysis.report import RecordedMove

__all__ = ["Capture"]


class Capture:
    """Subscriptions on ``node`` to ``/joint_states`` and the planner's trajectory (ROS message types only
    here; the moves it builds are plain data)."""

    def __init__(self, node: Any) -> None:
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory

        self._lock = threading.Lock()
        self._states: list[tuple[float, list[str], list[float], list[float]]] = []
        self._trajectories: list[Any] = []
        node.create_subscription(JointState, "/joint_states", self._on_state, 1000)
        node.create_subscription(JointTrajectory, "/planner_node/joint_trajectory", self._on_trajectory,
                                 TRAJECTORY_QOS)

    def _on_state(self, msg: Any) -> None:
        with self._lock:
            self._states.append((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, list(msg.name),
                                 list(msg.position), list(msg.velocity)))

    def _on_trajectory(self, msg: Any) -> None:
        with self._lock:
            self._trajectories.append(msg)

    def moves(self, reports: list[dict[str, str]]) -> list[Any]:
        """The moves with a plant report, in order; each measured until the next one starts."""

        with self._lock:
            states, trajs = list(self._states), list(self._trajectories)
        by_id = {plan_id_of(t): t for t in trajs}
        stamps = np.array([s[0] for s in states])
        starts = [float(r.get("started_at", "nan")) for r in reports]
        out: list[Any] = []
        for i, r in enumerate(reports):
            traj = by_id.get(r.get("plan_id", ""))
            if traj is None or not states:
                continue
            t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in traj.points])
            mv = RecordedMove(len(out) + 1, r.get("move", ""), 0, list(traj.joint_names), t,
                              np.array([list(p.positions) for p in traj.points]),
                              np.array([p.effort[0] for p in traj.points]) if traj.points[0].effort else np.zeros(0))
            mv.velocities = np.array([list(p.velocities) for p in traj.points])
            end = starts[i + 1] if i + 1 < len(starts) else np.inf
            sel = (stamps >= starts[i] - 0.5) & (stamps < end)
            rows = [states[k] for k in np.flatnonzero(sel)]
            mv.measured = {"t": np.array([s[0] for s in rows]), "names": rows[0][1] if rows else [],
                           "positions": np.array([s[2] for s in rows]), "velocities": np.array([s[3] for s in rows])}
            mv.start, mv.plant_report = starts[i], dict(r)
            out.append(mv)
        return out
