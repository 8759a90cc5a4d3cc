"""Conversions between core arrays and standard ROS messages."""
from __future__ import annotations

from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..analysis.plant import Move
from ..dynamics.profile import Samples
from ..bag.keys import PLAN_ID_PREFIX

__all__ = ["samples_to_trajectory", "trajectory_to_move", "duration_msg", "plan_id_of", "PLAN_ID_PREFIX"]


def duration_msg(seconds: float) -> Duration:
    ns = int(round(seconds * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)




def plan_id_of(msg: JointTrajectory) -> str:
    """The plan id a trajectory carries in ``header.frame_id`` ("" if none)."""
    fid = msg.header.frame_id
    return fid[len(PLAN_ID_PREFIX):] if fid.startswith(PLAN_ID_PREFIX) else ""


def samples_to_trajectory(samples: Samples, joints: list[int], effort: bool, stamp_ns: int = 0,
                          plan_id: str = "") -> JointTrajectory:
    """JointTrajectory of the joints ``joints`` (indices into ``samples.joint_names``).

    ``header.stamp`` is ``stamp_ns`` (0: "start on receipt", JTC's rule; else the time the first point
    applies, on the controller's clock); ``header.frame_id`` is ``plan:<plan_id>``; ``time_from_start``
    is ``k * period``; ``effort`` is filled only when ``effort`` is true (each actuated joint's effort
    input; other joints get 0).
    """
    msg = JointTrajectory()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp_ns) // 1_000_000_000, int(stamp_ns) % 1_000_000_000
    if plan_id:
        msg.header.frame_id = PLAN_ID_PREFIX + plan_id
    msg.joint_names = [samples.joint_names[i] for i in joints]
    pos, vel, acc = samples.positions[:, joints], samples.velocities[:, joints], samples.accelerations[:, joints]
    points = []
    for k, tk in enumerate(samples.t):
        pt = JointTrajectoryPoint()
        pt.positions = pos[k].tolist()
        pt.velocities = vel[k].tolist()
        pt.accelerations = acc[k].tolist()
        if effort:
            pt.effort = [float(v) for v in samples.joint_efforts[k, joints]]
        pt.time_from_start = duration_msg(float(tk))
        points.append(pt)
    msg.points = points
    return msg


MAX_TRAJECTORY_POINTS = 100_000
"""Most points a trajectory may have to be executed (JTC has no cap; a plant must not stall on one)."""


def trajectory_to_move(msg: JointTrajectory, joint: str | Sequence[str], label: str = "",
                       max_effort: float = float("inf")) -> Move:
    """The samples of ``joint`` in ``msg`` as a :class:`~robust_planner.analysis.plant.Move` (several joints: one
    column each, in the order given).

    Checks what JTC checks (points, sizes, strictly increasing times) plus finiteness, a point cap and
    ``|effort| <= max_effort``; raises ``ValueError`` with the reason.
    """
    names = list(msg.joint_names)
    wanted = [joint] if isinstance(joint, str) else list(joint)
    for jn in wanted:
        if jn not in names:
            raise ValueError(f"trajectory has no joint {jn!r} (joints: {names[:8]})")
    if not 2 <= len(msg.points) <= MAX_TRAJECTORY_POINTS:
        raise ValueError(f"trajectory must have 2 to {MAX_TRAJECTORY_POINTS} points, got {len(msg.points)}")
    for k, p in enumerate(msg.points):
        if len(p.positions) != len(names) or len(p.velocities) not in (0, len(names)) or \
                len(p.effort) not in (0, len(names)):
            raise ValueError(f"point {k}: positions, velocities and effort must have one entry per joint "
                             f"({len(names)}), got {len(p.positions)}, {len(p.velocities)}, {len(p.effort)}")
    cols = [names.index(jn) for jn in wanted]
    t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points])
    pos = np.array([[p.positions[i] for i in cols] for p in msg.points])
    vel = np.array([[p.velocities[i] if len(p.velocities) > i else 0.0 for i in cols] for p in msg.points])
    eff = None
    if msg.points and all(len(p.effort) == len(names) for p in msg.points):
        eff = np.array([[p.effort[i] for i in cols] for p in msg.points])
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))
            and (eff is None or np.all(np.isfinite(eff)))):
        raise ValueError("trajectory holds non-finite times, positions, velocities or efforts")
    if np.any(np.diff(t) <= 0):
        raise ValueError("time_from_start must increase strictly")
    if eff is not None and np.max(np.abs(eff)) > max_effort:
        raise ValueError(f"effort {np.max(np.abs(eff)):.4g} exceeds the plant's max_effort {max_effort:g}")
    if isinstance(joint, str):  # one joint: 1-D samples
        pos, vel, eff = pos[:, 0], vel[:, 0], None if eff is None else eff[:, 0]
    return Move(t, pos, vel, eff, label)
