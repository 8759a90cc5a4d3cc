"""Apply a plan to perturbed plants and measure the residual vibration.

Two ways of applying a plan:

* ``torque``: the planned input is applied open loop (the paper's test);
* ``position``: the actuated joints follow their planned positions exactly
  (an ideal position drive): at each instant the input is whatever makes the
  actuated joint's acceleration equal the planned one, ``f_v(x, u) = a(t)``.

After ``tf`` the input holds the goal (zero for the flexible joint) and the
simulation runs for a settle window. Metrics, per joint ``j``:

* ``peak[j] = max |q_j(t) - q_j,goal|`` over ``[tf, tf + settle]``;
* ``peak_to_peak[j] = max q_j - min q_j`` over the same window;
* ``residual_energy = E(x(tf)) - E(x_goal)`` with the model's energy
  (eqs. 30-32, eq. 32 corrected: ``U = k (dq^2/2 + dq^4/4)``), on the
  perturbed parameters. It is conserved after ``tf``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import PlanInputError
from ..dynamics.drive import position_input
from ..dynamics.kernel import compiled
from ..dynamics.metrics import residual_energy
from ..dynamics.pmp import nominal
from ..dynamics.profile import Profile, hold_input
from ..dynamics.simulation import input_segments, simulate_input
from ..util.budget import progress

__all__ = ["MODES", "Residual", "simulate", "residual", "residuals", "sweep", "parse_range"]

MODES = ("torque", "position")
DEFAULT_SETTLE = 10.0


@dataclass
class Residual:
    """Residual vibration of one plan on one plant.

    Attributes
    ----------
    parameters : dict of str to float
        The plant's parameters.
    mode : str
    residual_energy : float
        (J, or the model's energy unit).
    peak, peak_to_peak : dict of str to float
        Per joint name (rad or m).
    end_error : float
        ``max |x(tf) - goal|``.
    t : ndarray, shape (K,)
        Sample times over ``[0, tf + settle]`` (the move, then the settle window).
    states : ndarray, shape (K, n)
    inputs : ndarray, shape (K, n_u)
    """

    parameters: dict[str, float]
    mode: str
    residual_energy: float
    peak: dict[str, float]
    peak_to_peak: dict[str, float]
    end_error: float
    t: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    states: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))
    inputs: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))


def simulate(
    profile: Profile,
    parameters: Mapping[str, float] | None = None,
    mode: str = "torque",
    settle: float = DEFAULT_SETTLE,
    n_samples: int = 4001,
    trajectory: bool = True,
) -> Residual:
    """Apply ``profile`` to the plant with ``parameters`` and measure the residual.

    Parameters
    ----------
    profile : Profile
    parameters : mapping, optional
        Plant parameters (overrides of the plan's); e.g. ``{"k": 1.3}``.
    mode : {"torque", "position"}
    settle : float
        Settle window after ``tf`` (s), > 0.
    n_samples : int
        Samples of the returned trajectory over the settle window.
    trajectory : bool
        Return the trajectory (``t``, ``states``, ``inputs``); False keeps
        only the metrics.
    """
    return _run(profile, [parameters or {}], mode, settle, n_samples, trajectory)[0]


def residuals(profile: Profile, plants: Sequence[Mapping[str, float]], mode: str = "torque",
              settle: float = DEFAULT_SETTLE) -> list[Residual]:
    """The metrics of :func:`residual` on each plant of ``plants`` (parameter overrides), in their order.

    The plants are integrated together, as one stacked system of ``n * len(plants)`` states that reads
    the planned input once per step for all of them (the step is the one DOP853 takes for the stack,
    at :data:`~robust_planner.dynamics.simulation.RTOL`): the same metric as one :func:`residual` per
    plant, at a fraction of the input evaluations, which dominate a shaped command's simulation. The
    steps differ from one plant's alone: on a collocation plan, whose input has kinks at its mesh nodes,
    the energies differ by ~1e-6 relative (the accuracy either integration has there).
    """
    return _run(profile, list(plants), mode, settle, 2001, False) if len(plants) else []


def _run(profile: Profile, plants: list[Mapping[str, float]], mode: str, settle: float, n_samples: int,
         trajectory: bool) -> list[Residual]:
    """:func:`simulate` on the ``G = len(plants)`` plants at once (states stacked column by column)."""
    if mode not in MODES:
        raise PlanInputError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if not (np.isfinite(settle) and settle > 0):
        raise PlanInputError(f"settle window must be > 0 s, got {settle!r}")
    model = profile.model
    n, G = model.n, len(plants)
    params = [model.parameter_values({**profile.parameters, **pl}) for pl in plants]
    P = np.array([[pr[nm] for nm in model.param_names] for pr in params]).T  # (n_p, G)
    tf = profile.duration
    u_of_t, rhs = _drive(profile, params, mode)

    def stacked(z: np.ndarray, u: np.ndarray, pp: np.ndarray) -> np.ndarray:
        return rhs(z.reshape(n, G), u, pp).reshape(-1)

    x0 = np.repeat(np.asarray(profile.start, dtype=float)[:, None], G, axis=1).reshape(-1)
    t_move = np.linspace(0.0, tf, max(2, n_samples // 2)) if trajectory else None
    z_tf, t_m, z_m = simulate_input(stacked, x0, u_of_t, P, (0.0, tf), t_eval=t_move,
                                    breakpoints=profile.breakpoints)
    X_tf = z_tf.reshape(n, G).copy()
    if mode == "position":  # the drive holds the actuated joints at their final setpoint
        for j in model.actuated_joints:
            X_tf[model.state_index(j.position)] = profile.goal[model.state_index(j.position)]
            X_tf[model.state_index(j.velocity)] = 0.0
    t_win = np.linspace(tf, tf + settle, n_samples)
    _, t_s, z_s = simulate_input(stacked, X_tf.reshape(-1), u_of_t, P, (tf, tf + settle), t_eval=t_win)
    X_s = z_s.reshape(n, G, -1)
    out = []
    for g in range(G):
        peak, p2p = _swing(profile, X_s[:, g])
        x_tf = X_tf[:, g]
        e_res = float(residual_energy(model, x_tf, profile.goal, params[g]))
        miss = float(np.max(np.abs(x_tf - profile.goal)))
        if not trajectory:
            out.append(Residual(params[g], mode, e_res, peak, p2p, miss))
            continue
        t_all = np.concatenate([t_m, t_s[1:]])
        x_all = np.hstack([z_m.reshape(n, G, -1)[:, g], X_s[:, g, 1:]])
        if mode == "position":
            inputs = np.array([position_input(model, x, u_of_t(t), P[:, g]) for t, x in zip(t_all, x_all.T)])
        else:
            inputs = np.array([u_of_t(t)[:, g] for t in t_all])
        out.append(Residual(params[g], mode, e_res, peak, p2p, miss, t_all, x_all.T, inputs))
    return out


def _drive(profile: Profile, params: list[dict[str, float]], mode: str
           ) -> tuple[Callable[[float], np.ndarray], Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]]:
    """``(u_of_t, rhs)`` of the execution ``mode`` on the ``G = len(params)`` plants: ``rhs(X, u, P)``
    with ``X`` shape (n, G), ``P`` shape (n_p, G). In torque mode ``u_of_t`` is the planned effort,
    then each plant's holding effort, shape (n_u, G); in position mode it is the planned accelerations
    of the actuated joints (shape (n_act,), the same for every plant), imposed by the drive."""
    model, tf = profile.model, profile.duration
    dyn = nominal(model)
    F = compiled(dyn.F)  # the same values in C: called once per step for all the plants
    G = len(params)
    if mode == "torque":
        U_hold = np.array([hold_input(model, profile.goal, pr) for pr in params], dtype=float).T  # (n_u, G)

        def u_of_t(t: float) -> np.ndarray:
            if t > tf:
                return U_hold
            return np.repeat(np.asarray(profile.u(t), dtype=float).reshape(-1, 1), G, axis=1)

        def rhs(X: np.ndarray, U: np.ndarray, P: np.ndarray) -> np.ndarray:
            return np.asarray(F(X, U, P), dtype=float)

        return u_of_t, rhs
    act = model.actuated_joints
    jidx = [model.joints.index(j) for j in act]
    acc_fn = profile.acceleration_fn()

    def acc_of_t(t: float) -> np.ndarray:  # carries the planned accelerations
        if t > tf:
            return np.zeros(len(act))
        return acc_fn(t)[jidx]

    def rhs_pos(X: np.ndarray, acc: np.ndarray, P: np.ndarray) -> np.ndarray:  # acc: accelerations
        U = np.array([position_input(model, X[:, g], acc, P[:, g]) for g in range(G)], dtype=float).T
        return np.asarray(F(X, U, P), dtype=float)

    return acc_of_t, rhs_pos


def _swing(profile: Profile, x_s: np.ndarray) -> tuple[dict[str, float], dict[str, float]]:
    """Each joint's peak deviation from its goal and peak-to-peak swing over the settle window's states."""
    model = profile.model
    peak, p2p = {}, {}
    for j in model.joints:
        q = x_s[model.state_index(j.position)]
        qg = profile.goal[model.state_index(j.position)]
        peak[j.name] = float(np.max(np.abs(q - qg)))
        p2p[j.name] = float(np.max(q) - np.min(q))
    return peak, p2p


def end_energies(profile: Profile, param: str, values: Iterable[float]) -> np.ndarray:
    """Residual energy of ``profile`` in torque mode on the plants ``param = v`` for ``v`` in ``values``.

    All plants are integrated at once, as one stacked system (DOP853, rtol 1e-10), to ``tf``: after
    the move the torque is the holding input and a conservative plant keeps the energy it has there,
    which is what :func:`simulate` reports as ``residual_energy`` (same metric,
    :func:`robust_planner.dynamics.metrics.residual_energy`), at a fraction of its cost. Shape (len(values),).
    """
    model = profile.model
    vals = np.asarray(list(values), dtype=float)
    G = vals.size
    plist = []
    for v in vals:
        params = model.parameter_values({**profile.parameters, param: float(v)})
        plist.append([params[nm] for nm in model.param_names])
    P = np.array(plist).T  # (n_p, G)
    F = nominal(model).F
    n = model.n

    def rhs(t: float, y: np.ndarray, lo: float, hi: float) -> np.ndarray:
        u = np.asarray(profile.u(min(max(t, lo), hi)), dtype=float).reshape(-1, 1)
        return np.asarray(F(y.reshape(n, G), np.repeat(u, G, axis=1), P)).reshape(-1)

    y = np.repeat(np.asarray(profile.start, dtype=float)[:, None], G, axis=1).reshape(-1)
    for a, b, lo, hi in input_segments((0.0, profile.duration), profile.breakpoints):
        y = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-10, atol=1e-12, args=(lo, hi)).y[:, -1]
    XT = y.reshape(n, G)
    return np.array([float(residual_energy(model, XT[:, g], profile.goal,
                                           {**profile.parameters, param: float(vals[g])})) for g in range(G)])


def residual(profile: Profile, parameters: Mapping[str, float] | None = None, mode: str = "torque",
             settle: float = DEFAULT_SETTLE) -> Residual:
    """Alias of :func:`simulate` returning only the metrics (no trajectory)."""
    return simulate(profile, parameters, mode, settle, n_samples=2001, trajectory=False)


MAX_RANGE_POINTS = 10_000
"""Most plant values in one sweep (each is a simulation)."""


def parse_range(text: str) -> np.ndarray:
    """``"LO:HI:N"`` -> ``linspace(LO, HI, N)``, shape (N,); clear error otherwise.

    ``LO <= HI``; a range with ``LO < HI`` needs ``N >= 2`` (its two ends), ``LO:LO:1`` is one value.
    """
    parts = text.split(":")
    try:
        lo, hi, count = float(parts[0]), float(parts[1]), int(parts[2])
        if len(parts) != 3:
            raise ValueError
    except (ValueError, IndexError):
        raise PlanInputError(f"range must be LO:HI:N (e.g. 0.7:1.3:13), got {text!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi)) or count < 1:
        raise PlanInputError(f"range must have finite bounds and N >= 1, got {text!r}")
    if lo > hi:
        raise PlanInputError(f"range LO:HI:N must have LO <= HI, got {text!r} (write {parts[1]}:{parts[0]}:{count})")
    if lo < hi and count < 2:
        raise PlanInputError(f"range {text!r} has one point for two different ends: N must be >= 2 "
                             f"(or give LO:LO:1 for one value)")
    if count > MAX_RANGE_POINTS:
        raise PlanInputError(f"range must have N <= {MAX_RANGE_POINTS} (MAX_RANGE_POINTS), got {count}")
    return np.linspace(lo, hi, count)


def sweep(profile: Profile, values: Mapping[str, Iterable[float]] | tuple[str, Iterable[float]],
          mode: str = "torque", settle: float = DEFAULT_SETTLE) -> list[Residual]:
    """Residuals over a grid of parameter values.

    ``values`` maps parameter names to value lists; the full tensor grid is
    swept (e.g. ``{"k": [0.7, 1, 1.3], "m": [0.8, 1, 1.2]}`` is 9 plants).
    """
    if isinstance(values, tuple):
        values = {values[0]: values[1]}
    names = list(values)
    for nm in names:
        profile.model.param(nm)
    grids = np.meshgrid(*[np.asarray(list(values[n]), dtype=float) for n in names], indexing="ij")

    plants = [dict(zip(names, map(float, combo))) for combo in zip(*[g.ravel() for g in grids])]
    out: list[Residual] = []
    batches = [plants[i:i + SWEEP_BATCH] for i in range(0, len(plants), SWEEP_BATCH)]
    for batch in progress(batches, len(batches), f"batches of {SWEEP_BATCH} plants ({mode} mode)"):
        out.extend(residuals(profile, batch, mode, settle))
    return out


SWEEP_BATCH = 16
"""Plants integrated together by :func:`sweep` (:func:`residuals`); a batch is one progress step."""
