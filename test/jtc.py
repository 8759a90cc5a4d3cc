"""A stand-in for ros2_controllers' joint_trajectory_controller (JTC, jazzy): its acceptance rules and
its sampling, written from its documented behaviour, to check the trajectories we publish.

Acceptance (``validate_trajectory_msg``): all controller joints (no partial goals), non-empty names, non-empty
points, known names, last-point velocities zero (unless allowed), a non-zero ``header.stamp`` must not end in
the past, strictly increasing ``time_from_start``, ``positions`` of every joint at every point (velocities and
accelerations empty or one per joint), ``effort`` only with an effort command interface.

Sampling (``Trajectory::sample``): between two points, linear in position when either lacks velocities,
cubic with velocities, quintic with velocities and accelerations; effort linear; after the last point the
last point is held (its velocity, acceleration and effort included).
"""
from __future__ import annotations

import numpy as np

FLT_EPSILON = float(np.finfo(np.float32).eps)


def _t(d) -> float:
    return d.sec + d.nanosec * 1e-9


def validate(msg, joints: list[str], interfaces: set[str], now: float | None = None,
             allow_nonzero_velocity_at_end: bool = False) -> list[str]:
    """Reasons a JTC with ``joints`` and command ``interfaces`` would reject ``msg`` ([] = accepted)."""
    errors = []
    names = list(msg.joint_names)
    if len(names) != len(joints):
        errors.append("joints on incoming trajectory don't match the controller joints")
    if not names:
        return errors + ["empty joint names"]
    if not msg.points:
        return errors + ["empty trajectory"]
    errors += [f"joint {n} is not a controller joint" for n in names if n not in joints]
    if not allow_nonzero_velocity_at_end:
        errors += [f"last velocity of {names[i]} is not zero: {v!r}"
                   for i, v in enumerate(msg.points[-1].velocities) if abs(v) > FLT_EPSILON]
    start = _t(msg.header.stamp)
    if start != 0.0 and now is not None and start + _t(msg.points[-1].time_from_start) < now:
        errors.append("trajectory with a non-zero start time ends in the past")
    prev = None
    for i, p in enumerate(msg.points):
        tk = _t(p.time_from_start)
        if prev is not None and tk <= prev:
            errors.append(f"time between points {i - 1} and {i} is not strictly increasing")
        prev = tk
        if len(p.positions) != len(names):
            errors.append(f"point {i}: {len(p.positions)} positions for {len(names)} joints")
        for field in ("velocities", "accelerations"):
            v = getattr(p, field)
            if len(v) and len(v) != len(names):
                errors.append(f"point {i}: {len(v)} {field} for {len(names)} joints")
        if len(p.effort) and "effort" not in interfaces:
            errors.append("trajectories with effort fields are only supported for the 'effort' command interface")
    return errors


def sample(msg, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """JTC's state at ``t`` s from the trajectory start: positions, velocities, accelerations, effort."""
    pts = msg.points
    times = np.array([_t(p.time_from_start) for p in pts])
    dim = len(pts[0].positions)

    def full(p):
        z = np.zeros(dim)
        return (np.asarray(p.positions, float), np.asarray(p.velocities, float) if len(p.velocities) else z,
                np.asarray(p.accelerations, float) if len(p.accelerations) else z,
                np.asarray(p.effort, float) if len(p.effort) else z)

    if t >= times[-1]:
        return full(pts[-1])
    k = max(0, int(np.searchsorted(times, t, side="right")) - 1)
    a, b = pts[k], pts[k + 1]
    T, s = times[k + 1] - times[k], max(0.0, t - times[k])
    pa, va, aa, ea = full(a)
    pb, vb, ab, eb = full(b)
    eff = ea + (eb - ea) * s / T if (len(a.effort) and len(b.effort)) else np.zeros(dim)
    has_v = bool(len(a.velocities) and len(b.velocities))
    has_a = bool(len(a.accelerations) and len(b.accelerations))
    if not has_v:
        c1 = (pb - pa) / T
        return pa + c1 * s, c1, np.zeros(dim), eff
    if not has_a:  # cubic
        c2 = (-3 * pa + 3 * pb - 2 * va * T - vb * T) / T**2
        c3 = (2 * pa - 2 * pb + va * T + vb * T) / T**3
        return pa + va * s + c2 * s**2 + c3 * s**3, va + 2 * c2 * s + 3 * c3 * s**2, 2 * c2 + 6 * c3 * s, eff
    c2 = 0.5 * aa  # quintic
    c3 = (-20 * pa + 20 * pb - 3 * aa * T**2 + ab * T**2 - 12 * va * T - 8 * vb * T) / (2 * T**3)
    c4 = (30 * pa - 30 * pb + 3 * aa * T**2 - 2 * ab * T**2 + 16 * va * T + 14 * vb * T) / (2 * T**4)
    c5 = (-12 * pa + 12 * pb - aa * T**2 + ab * T**2 - 6 * va * T - 6 * vb * T) / (2 * T**5)
    pos = pa + va * s + c2 * s**2 + c3 * s**3 + c4 * s**4 + c5 * s**5
    vel = va + 2 * c2 * s + 3 * c3 * s**2 + 4 * c4 * s**3 + 5 * c5 * s**4
    acc = 2 * c2 + 6 * c3 * s + 12 * c4 * s**2 + 20 * c5 * s**3
    return pos, vel, acc, eff
