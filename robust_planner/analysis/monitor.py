"""Following an executed move on measured joint states: the tracking error, then the residual vibration.

A :class:`MoveMonitor` is fed the measured states of a plant executing a sampled plan (as they arrive,
e.g. on ``/joint_states``). Its time base is the trajectory's start stamp when it has one (a plant starts a
stamped trajectory at that instant), else the stamp of the first measurement at or after the plan's
publication (a plant starts a trajectory stamped 0 on receipt: the move's start within one measurement
period), given clocks that agree (one machine, or NTP). In position mode the state at tf changes fast (the
servo's own oscillation): its residual energy measured at 100 Hz can be far from the plant's exact one;
in torque mode, undamped, it is conserved over the window and measured well.

* the **tracking error** of each joint, the measured position minus the plan's position at the measurement's
  time into the move (linear interpolation of the samples; after ``tf`` the plan holds its goal);
* the **residual vibration** once ``tf + settle`` is reached, on the same definitions as the simulated plant's
  report (:class:`robust_planner.analysis.plant.MoveReport`): the peak-to-peak position of each joint over the
  settle window ``[tf, tf + settle]``, and the residual energy (:func:`~robust_planner.dynamics.metrics.residual_energy`)
  of the state at ``tf`` (linear between the measurements around it) with respect to the rest goal of the plan's final actuated positions
  (:func:`~robust_planner.dynamics.rest.rest_goal`), with the model parameters given (the planner's).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..dynamics.metrics import residual_energy
from ..dynamics.rest import rest_goal
from ..models.base import Model

__all__ = ["MoveMonitor", "Residual"]


@dataclass(frozen=True)
class Residual:
    """The residual vibration of a move measured over its settle window.

    Attributes
    ----------
    peak_to_peak : tuple of float
        (rad or m) Per joint, in :attr:`MoveMonitor.joint_names` order.
    energy : float
        (J) Residual energy of the state measured at tf.
    samples : int
        Measurements in the settle window.
    """

    peak_to_peak: tuple[float, ...]
    energy: float
    samples: int


@dataclass
class MoveMonitor:
    """Follow one move; see the module.

    Parameters
    ----------
    model : Model
    parameters : mapping of str to float
        The model parameters the residual energy is evaluated with.
    joint_names : sequence of str
        The names of the model's joints on the wire, in the model's joint order.
    t : ndarray, shape (K,)
        (s) The plan's sample times, from 0 to at least ``tf``.
    positions : ndarray, shape (K, n_joints)
        The plan's positions of every joint.
    tf : float
        (s) The plan's duration.
    settle : float
        (s) The settle window after tf.
    start_after : float
        (s, the measurements' clock) Measurements stamped at or before this are not of the move (the stamp of
        the last measurement before the plan was published: one still queued would start the clock early).
    start_at : float or None
        (s, the measurements' clock) When the move starts, if known (a trajectory stamped for that instant):
        the time base, instead of the first measurement.
    """

    model: Model
    parameters: Mapping[str, float]
    joint_names: Sequence[str]
    t: np.ndarray
    positions: np.ndarray
    tf: float
    settle: float
    start_after: float = -np.inf
    start_at: float | None = None
    _t0: float | None = field(default=None, init=False)
    _last: float = field(default=-np.inf, init=False)
    _at_tf: tuple[np.ndarray, np.ndarray] | None = field(default=None, init=False)
    _before: tuple[float, np.ndarray, np.ndarray] | None = field(default=None, init=False)
    _window: list[np.ndarray] = field(default_factory=list, init=False)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.positions = np.asarray(self.positions, dtype=float).reshape(self.t.size, -1)
        if self.positions.shape[1] != len(self.model.joints) or len(self.joint_names) != len(self.model.joints):
            raise ValueError(f"expected positions of shape (K, {len(self.model.joints)}) and "
                             f"{len(self.model.joints)} joint names, got {self.positions.shape} and "
                             f"{len(self.joint_names)}")

    def planned(self, tm: float) -> np.ndarray:
        """The plan's joint positions at ``tm`` s into the move (shape (n_joints,); the last sample after it)."""
        return np.array([np.interp(tm, self.t, self.positions[:, j]) for j in range(self.positions.shape[1])])

    def feed(self, stamp: float, names: Sequence[str], position: Sequence[float],
             velocity: Sequence[float]) -> tuple[float, np.ndarray] | None:
        """One measurement at ``stamp`` (s, any clock that the measurements share); returns (time into the
        move, tracking error per joint, shape (n_joints,)), or None for a measurement that lacks a joint's
        position or velocity, is older than the last one, or comes after the settle window."""
        index = {n: i for i, n in enumerate(names)}
        if any(n not in index for n in self.joint_names) or len(position) != len(names) \
                or len(velocity) != len(names) or stamp <= self._last or self.done \
                or stamp <= self.start_after or (self.start_at is not None and stamp < self.start_at):
            return None
        q = np.array([position[index[n]] for n in self.joint_names], dtype=float)
        v = np.array([velocity[index[n]] for n in self.joint_names], dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            return None
        if self._t0 is None:
            self._t0 = stamp if self.start_at is None else self.start_at
        self._last = stamp
        tm = stamp - self._t0
        if tm >= self.tf - 1e-9:
            if self._at_tf is None:  # the state at tf: linear between the measurements around it
                self._at_tf = (q, v) if self._before is None else _between(self._before, (tm, q, v), self.tf)
            self._window.append(q)
        else:
            self._before = (tm, q, v)
        return tm, q - self.planned(tm)

    def planned_state(self, tm: float, velocities: np.ndarray) -> np.ndarray:
        """The plan's state at ``tm`` s into the move, shape (n,): the joints' positions and ``velocities``
        (the plan's, shape (K, n_joints)) interpolated; states that are neither are 0."""
        m = self.model
        v = np.asarray(velocities, dtype=float).reshape(self.t.size, -1)
        x = np.zeros(m.n)
        for j, joint in enumerate(m.joints):
            x[m.state_index(joint.position)] = np.interp(tm, self.t, self.positions[:, j])
            x[m.state_index(joint.velocity)] = np.interp(tm, self.t, v[:, j])
        return x

    @property
    def start_stamp(self) -> float | None:
        """(s) Stamp of the move's first measurement (its start, within one period); None before it."""
        return self._t0

    @property
    def elapsed(self) -> float:
        """(s) Time into the move of the latest measurement (0 before the first)."""
        return 0.0 if self._t0 is None else self._last - self._t0

    @property
    def done(self) -> bool:
        """Whether the settle window is over (a measurement at or past ``tf + settle`` was fed)."""
        return self._t0 is not None and self._last - self._t0 >= self.tf + self.settle - 1e-9

    def residual(self) -> Residual:
        """The residual vibration over the settle window measured so far (see the module).

        Raises ``ValueError`` before a measurement at tf arrived.
        """
        if self._at_tf is None:
            raise ValueError(f"no measurement at or after tf = {self.tf:g} s yet")
        m = self.model
        w = np.array(self._window)
        q, v = self._at_tf
        x = np.zeros(m.n)
        for j, joint in enumerate(m.joints):
            x[m.state_index(joint.position)] = q[j]
            x[m.state_index(joint.velocity)] = v[j]
        actuated = [j for j, joint in enumerate(m.joints) if joint.actuated]
        goal = rest_goal(m, self.positions[-1, actuated].tolist(), self.parameters)
        energy = float(residual_energy(m, x, goal, self.parameters))
        return Residual(tuple(float(p) for p in np.ptp(w, axis=0)), energy, int(w.shape[0]))


def _between(a: tuple[float, np.ndarray, np.ndarray], b: tuple[float, np.ndarray, np.ndarray],
             t: float) -> tuple[np.ndarray, np.ndarray]:
    """(positions, velocities) at ``t`` between the measurements ``a`` and ``b`` (time, q, v), linearly."""
    (ta, qa, va), (tb, qb, vb) = a, b
    w = 0.0 if tb <= ta else min(1.0, max(0.0, (t - ta) / (tb - ta)))
    return qa + w * (qb - qa), va + w * (vb - va)
