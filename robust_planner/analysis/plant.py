"""Fixed-step plant simulator that executes sampled trajectories (no ROS here).

The plant node wraps this class. It integrates the model with classical RK4
at a fixed step (1 ms by default) with the input held over each step, and
executes a sampled trajectory of the actuated joints (every one at once, each by its own input) in one
of two modes:

* ``torque``: the effort samples are applied open loop (linear interpolation,
  evaluated at every RK4 stage);
* ``position``: a motor position loop ``u = u_ff + kp (q_ref - q) + kd (v_ref - v)``
  tracks the planned motor position and velocity, with the effort samples
  as feedforward ``u_ff`` (zero when the trajectory carries none).

After the last sample the reference holds (torque: the last effort; position:
the last position with zero velocity, and the last effort as feedforward) for a settle window, after which
the residual vibration of the move is reported; the last effort stays applied until the next move, as a
drive keeps its last command (a planned move ends on the holding effort: zero for a plant that needs none,
gravity's torques for an arm in a vertical plane). A reset puts the plant at rest on the effort that holds it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..errors import PlanInputError
from ..models.base import Model
from ..dynamics.metrics import peak_to_peak, residual_energy
from ..dynamics.pmp import nominal
from ..dynamics.rest import holding_input, rest_goal

__all__ = ["Move", "MoveReport", "PlantSimulator"]


@dataclass
class Move:
    """A sampled trajectory of the actuated joints.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Times from the start of the move (s), strictly increasing.
    position, velocity : ndarray, shape (K,) or (K, n_act)
        One column per actuated joint, in the model's order ((K,): a model with one).
    effort : ndarray, shape (K,) or (K, n_act), or None
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray | None = None
    label: str = ""


@dataclass
class MoveReport:
    """Residual vibration of one executed move over the settle window."""

    label: str
    duration: float
    peak_effort: float
    peak_to_peak: dict[str, float]
    residual_energy: float
    mode: str


@dataclass
class PlantSimulator:
    """Plant state and fixed-step integration.

    Parameters
    ----------
    model : Model
    parameters : mapping
        True plant parameters (overrides of the nominal ones).
    mode : {"torque", "position"}
    kp, kd : float
        Position-loop gains (effort per rad, effort per rad/s).
    dt : float
        Integration step (s), <= 1e-3 for 1 kHz or faster.
    settle : float
        Settle window after a move (s).
    damping : float
        (1/s) Viscous damping the model lacks: every joint's acceleration gets ``-damping * velocity``.
    """

    model: Model
    parameters: Mapping[str, float]
    mode: str = "torque"
    kp: float = 400.0
    kd: float = 40.0
    dt: float = 1e-3
    settle: float = 10.0
    damping: float = 0.0
    x: np.ndarray = field(default_factory=lambda: np.zeros(0))  # the start state (empty: all zeros)
    t: float = 0.0

    def __post_init__(self) -> None:
        if self.mode not in ("torque", "position"):
            raise PlanInputError(f"mode must be torque or position, got {self.mode!r}")
        self._params = self.model.parameter_values(dict(self.parameters))
        self._p = np.array([self._params[n] for n in self.model.param_names])
        self._sys = nominal(self.model)
        act = self.model.actuated_joints
        self._qi = np.array([self.model.state_index(j.position) for j in act])
        self._vi = np.array([self.model.state_index(j.velocity) for j in act])
        self._ui = np.array([self.model.effort_of(j) for j in act])
        self._vel = np.array([self.model.state_index(j.velocity) for j in self.model.joints])
        if self.x.size == 0:
            self.x = np.zeros(self.model.n)
        self.x = np.asarray(self.x, dtype=float).copy()
        self.u = np.zeros(len(self.model.inputs))
        self._move: Move | None = None
        self._t0 = 0.0
        self._window: list[np.ndarray] = []
        self._peak_effort = 0.0
        self._x_end: np.ndarray | None = None  # the state at tf (its residual energy is reported)
        self._hold = self._holding(self.x)  # the actuated joints' effort while no move runs, shape (n_act,)

    def _holding(self, x: np.ndarray) -> np.ndarray:
        """The effort that holds ``x`` still (shape (n_act,); 0 where none is finite): under gravity the drive
        holds the arm where it was put, as a real one does before its first command."""
        u = np.nan_to_num(holding_input(self.model, x, self._params)[0])
        return np.asarray(u[self._ui], dtype=float)

    def reset(self, x: list[float] | np.ndarray) -> None:
        """Put the plant at rest in state ``x`` and abandon any move."""
        self.x = np.asarray(x, dtype=float).copy()
        self.u = np.zeros(len(self.model.inputs))
        self._move = None
        self._hold = self._holding(self.x)

    @property
    def busy(self) -> bool:
        return self._move is not None

    def check(self, move: Move) -> None:
        """Raise :class:`PlanInputError` with the reason when this plant cannot execute ``move`` in its mode."""
        if move.t.size < 2 or np.any(np.diff(move.t) <= 0):
            raise PlanInputError("trajectory times must increase strictly and have at least 2 points")
        if self.mode == "torque" and move.effort is None:
            raise PlanInputError("torque mode needs effort in the trajectory (set the planner's publish_effort, "
                                 "or run the plant in position mode)")
        n_act = self._qi.size
        for name in ("position", "velocity", "effort"):
            a = getattr(move, name)
            if a is not None and np.asarray(a).reshape(move.t.size, -1).shape[1] != n_act:
                raise PlanInputError(f"the trajectory's {name} must have one column per actuated joint ({n_act}), "
                                     f"got shape {np.shape(a)}")

    def start(self, move: Move) -> None:
        """Begin executing ``move`` now (replaces any move in progress); :meth:`check` first."""
        self.check(move)
        self._move, self._t0 = move, self.t
        self._window, self._peak_effort, self._x_end = [], 0.0, None

    def _reference(self, tm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and effort references of the actuated joints at ``tm``, shape (n_act,) each."""
        m = self._move
        assert m is not None
        n = self._qi.size
        ff = np.zeros(n) if m.effort is None else _interp(tm, m.t, m.effort, n)
        if tm >= m.t[-1]:
            return _columns(m.position, m.t.size, n)[-1], np.zeros(n), ff
        return _interp(tm, m.t, m.position, n), _interp(tm, m.t, m.velocity, n), ff

    def _control(self, t: float, x: np.ndarray) -> np.ndarray:
        """Input at time ``t`` in state ``x`` (continuous-time controller model)."""
        u = np.zeros(len(self.model.inputs))
        if self._move is None:  # the last command held: its effort (the holding effort of a planned move)
            u[self._ui] = self._hold
            if self.mode == "position":  # and the motors damped where they are
                u[self._ui] -= self.kd * x[self._vi]
            return u
        tm = t - self._t0
        # after tf the effort reference is the move's last sample: the holding effort of a planned move (0 for a
        # plant that needs none), as a drive keeps its last command
        q_ref, v_ref, ff = self._reference(tm)
        if self.mode == "torque":
            u[self._ui] = ff
        else:
            u[self._ui] = ff + self.kp * (q_ref - x[self._qi]) + self.kd * (v_ref - x[self._vi])
        return u

    def _f(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        dx = np.array(self._sys.F(x, u, p), dtype=float)
        if self.damping:
            dx[self._vel] -= self.damping * x[self._vel]
        return dx

    def _rk4(self, t: float, h: float, x: np.ndarray) -> np.ndarray:
        f, p, c = self._f, self._p, self._control
        k1 = f(x, c(t, x), p)
        x2 = x + h / 2 * k1
        k2 = f(x2, c(t + h / 2, x2), p)
        x3 = x + h / 2 * k2
        k3 = f(x3, c(t + h / 2, x3), p)
        x4 = x + h * k3
        k4 = f(x4, c(t + h, x4), p)
        return np.asarray(x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), dtype=float)

    def _knots_in(self, t: float, h: float) -> list[float]:
        """The move's sample times (and its end) strictly inside ``(t, t + h)``, on the plant clock.

        The input has a corner at every sample (linear interpolation) and jumps at the end of the move
        (from u(tf) to the holding effort): an RK4 step across one is split there, so that the
        plant integrates as accurately as an offline reference (its report agrees to well under 0.5 %).
        """
        m = self._move
        if m is None:
            return []
        lo, hi = t - self._t0, t + h - self._t0
        if hi <= m.t[0] or lo >= m.t[-1]:
            return []
        i, j = int(np.searchsorted(m.t, lo, side="right")), int(np.searchsorted(m.t, hi, side="left"))
        eps = 1e-12 * max(1.0, abs(hi))
        return [self._t0 + float(tk) for tk in m.t[i:j] if lo + eps < tk < hi - eps]

    def step(self) -> MoveReport | None:
        """Advance one step ``dt``; returns a report when a move's settle window ends.

        Classical RK4, the step split at the move's samples inside it (:meth:`_knots_in`); the state at
        the move's end ``tf`` is kept exactly there, for the residual energy of the report.
        """
        h, t = self.dt, self.t
        self.u = self._control(t, self.x)
        a, x = t, self.x
        end_at = self._t0 + float(self._move.t[-1]) if self._move is not None else None
        for b in [*self._knots_in(t, h), t + h]:
            x = self._rk4(a, b - a, x)
            if end_at is not None and self._x_end is None and abs(b - end_at) <= 1e-9:
                self._x_end = x.copy()
            a = b
        self.x = x
        self.t += h
        if self._move is None:
            return None
        tm = self.t - self._t0
        end = float(self._move.t[-1])
        self._peak_effort = max(self._peak_effort, float(np.max(np.abs(self.u[self._ui]))))
        if tm >= end:
            if self._x_end is None:
                self._x_end = self.x.copy()
            self._window.append(self.x.copy())
        if tm >= end + self.settle:
            w = np.array(self._window)
            p2p = peak_to_peak(self.model, w.T)
            goal = rest_goal(self.model, _columns(self._move.position, self._move.t.size, self._qi.size)[-1],
                             self._params)
            assert self._x_end is not None  # set at tf, before the settle window ends
            e_res = float(residual_energy(self.model, self._x_end, goal, self._params))
            report = MoveReport(self._move.label, end, self._peak_effort, p2p, e_res, self.mode)
            self._hold = self._reference(tm)[2]
            self._move = None
            return report
        return None


def _columns(a: np.ndarray, k: int, n: int) -> np.ndarray:
    """``a`` as shape (k, n): one column per actuated joint."""
    return np.asarray(a, dtype=float).reshape(k, n)


def _interp(tm: float, t: np.ndarray, a: np.ndarray, n: int) -> np.ndarray:
    """Every column of ``a`` (samples at ``t``) interpolated linearly at ``tm``, shape (n,)."""
    cols = _columns(a, t.size, n)
    return np.array([np.interp(tm, t, cols[:, i]) for i in range(n)])
