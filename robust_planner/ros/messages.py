"""Conversions between core arrays and standard ROS messages."""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..plant import Move
from ..profile import Samples
from .keys import PLAN_ID_PREFIX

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
    is ``k * period``; ``effort`` is filled only when ``effort`` is true (the effort input belongs to
    the actuated joint; other joints get 0).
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
            pt.effort = [float(samples.effort[k]) if i == 0 else 0.0 for i in range(len(joints))]
        pt.time_from_start = duration_msg(float(tk))
        points.append(pt)
    msg.points = points
    return msg


def trajectory_to_move(msg: JointTrajectory, joint: str, label: str = "") -> Move:
    """The samples of ``joint`` in ``msg`` as a :class:`~robust_planner.plant.Move`."""
    if joint not in msg.joint_names:
        raise ValueError(f"trajectory has no joint {joint!r} (joints: {list(msg.joint_names)})")
    i = list(msg.joint_names).index(joint)
    t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points])
    pos = np.array([p.positions[i] for p in msg.points])
    vel = np.array([p.velocities[i] if len(p.velocities) > i else 0.0 for p in msg.points])
    eff = None
    if msg.points and all(len(p.effort) > i for p in msg.points):
        eff = np.array([p.effort[i] for p in msg.points])
    return Move(t, pos, vel, eff, label)
