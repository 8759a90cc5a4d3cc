"""Baselines and the robustness comparison: nominal plan, robust plan, ZV / ZVD / EI shapers.

Input shapers (Singer and Seering 1990; Vaughan, Yano and Singhose 2008), for an
undamped mode of frequency ``omega`` (rad/s), half period ``T/2 = pi / omega``:

* ZV:  amplitudes ``[1, 1] / 2`` at ``[0, T/2]``;
* ZVD: ``[1, 2, 1] / 4`` at ``[0, T/2, T]``;
* EI (tolerable vibration ``V``): ``[(1+V)/4, (1-V)/2, (1+V)/4]`` at ``[0, T/2, T]``.

A shaped command is the convolution of the shaper with a smooth nominal
command, here the nominal minimum-effort plan of duration ``T0``:
``u(t) = sum_i A_i u0(t - t_i)`` (torque mode) or, for a position drive,
``a(t) = sum_i A_i a0(t - t_i)`` for the actuated joint's acceleration. The
shaper is designed on the linearised plant at the goal: in torque mode the
mode of ``dx/dt = M x + G u``; in position mode the mode left when the
actuated joint is imposed, ``M - G M_v / G_v``.
"""
from __future__ import annotations

import math
from pathlib import Path
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
import sympy as sp

from .errors import InfeasibleError, PlanInputError
from .evaluation import MODES, Residual, residual, simulate
from .linear import linearize
from .models import get_model
from .models.base import A_REF, Q_REF, Model
from .pmp import derive
from .drive import position_input
from .search import shortest
from .profile import Profile, hold_input
from .sensitivity import parse_terms
from .solver import plan, shortest_duration

__all__ = ["SHAPERS", "BASES", "shaper", "natural_frequency", "shaped_profile", "retarget", "Command",
           "CommandMetrics", "Comparison", "build_commands", "compare_commands", "run_comparison",
           "statements", "effort_trace", "rigid_profile", "to_markdown"]

SHAPERS = ("ZV", "ZVD", "EI")
BASES = ("equal duration", "equal peak")
INSENSITIVE = 0.05  # insensitivity: every joint's residual peak below 5 % of its excursion during the move


def shaper(kind: str, omega: float, vtol: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Amplitudes and times (s) of an undamped ZV, ZVD or EI shaper; amplitudes sum to 1."""
    if not (math.isfinite(omega) and omega > 0):
        raise PlanInputError(f"shaper frequency must be > 0 rad/s, got {omega!r}")
    half = math.pi / omega
    if kind == "ZV":
        return np.array([0.5, 0.5]), np.array([0.0, half])
    if kind == "ZVD":
        return np.array([0.25, 0.5, 0.25]), np.array([0.0, half, 2 * half])
    if kind == "EI":
        return np.array([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4]), np.array([0.0, half, 2 * half])
    raise PlanInputError(f"shaper must be one of {', '.join(SHAPERS)}, got {kind!r}")


def natural_frequency(model: Model, goal: Sequence[float], parameters: dict[str, float], mode: str) -> float:
    """Lowest non-zero modal frequency (rad/s) of the plant linearised at ``goal``."""
    system = derive(model, (), False)
    p = np.array([parameters[n] for n in model.param_names])
    lin = linearize(system, np.asarray(goal, dtype=float), p)
    M = lin.M
    if mode == "position":
        v = model.state_index(model.actuated_joints[0].velocity)
        g = lin.G[:, model.effort_index]
        M = M - np.outer(g, M[v]) / g[v]
    freqs = np.abs(np.linalg.eigvals(M).imag)
    freqs = freqs[freqs > 1e-9]
    if freqs.size == 0:
        raise PlanInputError(f"the linearised {model.name} has no oscillatory mode in {mode} mode")
    return float(freqs.min())


def rigid_profile(model: Model, start: np.ndarray, goal: np.ndarray, parameters: dict[str, float],
                  duration: float) -> Profile:
    """The smooth command a shaper is convolved with: a rigid-body minimum-effort move.

    Every joint follows the double integrator's minimum-effort path
    ``q_j(t) = q_j0 + (q_jg - q_j0) (3 s^2 - 2 s^3)``, ``s = t / T0``
    (acceleration linear in time); the effort is the model's
    :attr:`~Model.rigid_effort` along it, e.g. ``(J1 + J2) a(t)`` for the
    flexible joint. Without ``rigid_effort`` the nominal minimum-effort plan
    of duration ``T0`` is used instead.
    """
    if model.rigid_effort is None:
        res = plan(model, start, goal, duration, (), None, parameters)
        if not res.success:
            raise InfeasibleError(f"nominal base command of {duration:.3f} s failed: {res.message}")
        return res.profile()
    act = model.actuated_joints[0]
    pos = [model.state_index(j.position) for j in model.joints]
    vel = [model.state_index(j.velocity) for j in model.joints]
    d = goal[pos] - start[pos]
    ia = model.state_index(act.position)
    eff = sp.lambdify((Q_REF, A_REF) + tuple(model.params), model.rigid_effort, "numpy")
    p = [parameters[n] for n in model.param_names]

    def shape(t: np.ndarray, order: int) -> np.ndarray:
        s = np.clip(np.atleast_1d(np.asarray(t, dtype=float)) / duration, 0.0, 1.0)
        return [3 * s**2 - 2 * s**3, (6 * s - 6 * s**2) / duration, (6 - 12 * s) / duration**2][order]

    def x_fn(t: np.ndarray) -> np.ndarray:
        x = np.tile(start, (np.atleast_1d(t).size, 1)).astype(float)
        x[:, pos] = start[pos] + np.outer(shape(t, 0), d)
        x[:, vel] = np.outer(shape(t, 1), d)
        return x

    def a_fn(t: np.ndarray) -> np.ndarray:
        return np.outer(shape(t, 2), d)

    def u_fn(t: np.ndarray) -> np.ndarray:
        u = np.zeros((np.atleast_1d(t).size, len(model.inputs)))
        u[:, model.effort_index] = eff(start[ia] + shape(t, 0) * (goal[ia] - start[ia]),
                                       shape(t, 2) * (goal[ia] - start[ia]), *p)
        return u

    t = np.linspace(0.0, duration, max(2, int(math.ceil(duration / 1e-3)) + 1))
    return Profile(model, dict(parameters), start, goal, duration, t, x_fn(t), u_fn(t), u_fn, x_fn, a_fn)


def shaped_profile(base: Profile, amplitudes: np.ndarray, times: np.ndarray) -> Profile:
    """Convolution of ``base`` (rest to rest on ``[0, T0]``) with impulses ``amplitudes`` at ``times``.

    Inputs, accelerations and states are superposed:
    ``u(t) = sum_i A_i u0(t - t_i)`` (before 0 and after ``T0``, ``u0`` is the
    input that holds the start and the goal at rest); the states are exact for a linear plant only,
    and serve as the planned reference.
    """
    T0 = base.duration
    tf = T0 + float(times[-1])
    u_start, u_goal = hold_input(base.model, base.start, base.parameters), hold_input(base.model, base.goal, base.parameters)

    def window(fn, t, before, after):  # type: ignore[no-untyped-def]
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = 0.0
        for a, ti in zip(amplitudes, times):
            tt = t - ti
            inside = ((tt >= 0) & (tt <= T0))[:, None]
            held = np.where((tt < 0)[:, None], before[None, :], after[None, :])
            out = out + a * np.where(inside, fn(np.clip(tt, 0, T0)), held)
        return out

    zero_a = np.zeros(len(base.model.joints))

    def u_fn(t):  # type: ignore[no-untyped-def]
        return window(base.u_many, t, u_start, u_goal)

    def a_fn(t):  # type: ignore[no-untyped-def]
        return window(base.accelerations, t, zero_a, zero_a)

    def x_fn(t):  # type: ignore[no-untyped-def]
        return window(base.x, t, base.start, base.goal)

    t = np.linspace(0.0, tf, max(2, int(math.ceil(tf / 1e-3)) + 1))
    return Profile(base.model, dict(base.parameters), base.start, base.goal, tf, t, x_fn(t), u_fn(t),
                   u_fn, x_fn, a_fn)


def retarget(profile: Profile, model: Model) -> Profile:
    """A plan of a position-drive model, expressed as a plan of ``model``.

    ``profile`` belongs to a model whose inputs are the actuated joints'
    accelerations (e.g. ``flexible_joint_position``); ``model`` has the same
    states and joints but a force or torque input (``flexible_joint``). The
    states and accelerations are kept; the inputs are those that make
    ``model``'s actuated joints follow the planned accelerations ``a`` on the
    nominal parameters, ``u = G^-1 (a - f_v(x, 0))`` with ``G = df_v/du``.
    """
    src = profile.model
    if src.state_names != model.state_names or [j.name for j in src.joints] != [j.name for j in model.joints]:
        raise PlanInputError(f"cannot express a {src.name} plan as a {model.name} plan: "
                             f"states {src.state_names} vs {model.state_names}")
    params = model.parameter_values({k: v for k, v in profile.parameters.items() if k in model.param_names})
    p = np.array([params[n] for n in model.param_names])
    jidx = [model.joints.index(j) for j in model.actuated_joints]

    def input_fn(t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        xs = profile.x(t)
        acc = profile.accelerations(t)[:, jidx]
        return np.array([position_input(model, x, a, p) for x, a in zip(xs, acc)]).reshape(t.size, -1)

    return Profile(model, params, profile.start, profile.goal, profile.duration, profile.t, profile.states,
                   input_fn(profile.t), input_fn, profile.x, profile.accelerations)


@dataclass
class Command:
    """A command executed in one mode.

    Attributes
    ----------
    name : str
    mode : {"torque", "position"}
        The execution mode it is evaluated in.
    profile : Profile or None
        None when the command cannot be built (``note`` says why).
    note : str
        How it was made (or why it is missing).
    """

    name: str
    mode: str
    profile: Profile | None
    note: str = ""

    @property
    def duration(self) -> float:
        return math.nan if self.profile is None else self.profile.duration


@dataclass
class CommandMetrics:
    """Metrics of one command in one mode over a parameter range.

    Attributes
    ----------
    duration : float
        (s); NaN when the command could not be built.
    peak_effort, cost : float
        ``max |u|`` and ``int u^2/2 dt`` of the effort input executed on the
        nominal plant in ``mode``.
    values, residual_energy, peak_to_peak, peak : list of float
        Per parameter value: residual energy, and the largest peak-to-peak
        and peak residual over the joints.
    worst_energy, worst_at, worst_peak_to_peak : float
        Worst case over the requested values (the whole ``--range``).
    insensitivity : (float, float) or None
        Contiguous parameter range around the nominal value where the peak
        residual of every joint stays below 5 % of that joint's largest
        excursion from the goal during the nominal plan's move (the same
        yardstick for every command), each joint in its own unit (edges
        interpolated).
    """

    name: str
    mode: str
    duration: float
    peak_effort: float
    cost: float
    values: list[float]
    residual_energy: list[float]
    peak_to_peak: list[float]
    peak: list[float]
    worst_energy: float
    worst_at: float
    worst_peak_to_peak: float
    insensitivity: tuple[float, float] | None
    note: str = ""

    @property
    def insensitivity_width(self) -> float:
        return 0.0 if self.insensitivity is None else self.insensitivity[1] - self.insensitivity[0]

    def to_dict(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in ("name", "mode", "duration", "peak_effort", "cost", "worst_energy",
                                           "worst_at", "worst_peak_to_peak", "note")}
        d["insensitivity"] = list(self.insensitivity) if self.insensitivity else None
        d["insensitivity_width"] = self.insensitivity_width
        d["residual"] = [{"value": v, "residual_energy": e, "peak_to_peak": pp, "peak": pk}
                         for v, e, pp, pk in zip(self.values, self.residual_energy, self.peak_to_peak, self.peak)]
        return d


def effort_trace(profile: Profile, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """Effort of executing ``profile`` on the nominal plant in ``mode`` over ``[0, tf]``.

    In torque mode the effort is the command itself (sampled every 0.25 ms);
    in position mode it is what the ideal drive applies, from a simulation.

    Returns
    -------
    t, u : ndarray, shape (K,)
        Times (s) and effort (model units).
    """
    if mode == "torque":
        t = np.linspace(0.0, profile.duration, int(math.ceil(profile.duration / 2.5e-4)) + 1)
        return t, profile.u_many(t)[:, profile.model.effort_index]
    r = simulate(profile, None, mode, settle=1e-3, n_samples=8001)
    move = r.t <= profile.duration
    return r.t[move], r.inputs[move, profile.model.effort_index]


def _peak(profile: Profile, mode: str) -> tuple[float, float]:
    """Peak effort and cost ``int u^2/2 dt`` of executing ``profile`` on the nominal plant in ``mode``."""
    t, u = effort_trace(profile, mode)
    return float(np.max(np.abs(u))), float(np.trapezoid(0.5 * u**2, t))


def _stretch(make: Callable[[float], Profile], mode: str, limit: float, t_lo: float) -> Profile:
    """Shortest ``T >= t_lo`` (to 1 ms) at which ``make(T)``'s peak effort in ``mode`` is ``<= limit``.

    The peak of a minimum-effort command falls monotonically with its duration.
    """
    def probe(T: float) -> tuple[bool, Profile]:
        cmd = make(T)
        return _peak(cmd, mode)[0] <= limit * (1 + 1e-9), cmd

    found = shortest(probe, max(2 * t_lo, 0.5), 1e-3, 120.0, grow=1.5, lo=t_lo)
    if found.value is None:
        raise InfeasibleError(f"no command meets effort limit {limit:g} within 120 s")
    return found.value


class _Plans:
    """Plans shared between the execution modes (a robust search costs seconds)."""

    def __init__(self, model: Model, start, goal, params: dict[str, float]) -> None:  # type: ignore[no-untyped-def]
        self.model, self.start, self.goal, self.params = model, start, goal, params
        self.memo: dict[tuple, Profile] = {}

    def torque_plan(self, robust: tuple[str, ...], duration: float | None, limit: float | None) -> Profile:
        key = ("torque", robust, duration, limit)
        if key not in self.memo:
            if duration is None:
                assert limit is not None
                res = shortest_duration(self.model, self.start, self.goal, limit, robust, self.params)
            else:
                res = plan(self.model, self.start, self.goal, duration, robust, limit, self.params)
            if not res.success:
                raise InfeasibleError(f"{'robust' if robust else 'nominal'} plan failed: {res.message}")
            self.memo[key] = res.profile()
        return self.memo[key]

    def position_plan(self, robust: tuple[str, ...], duration: float | None, limit: float | None) -> Profile:
        """Robust plan of the position-drive variant, as a plan of the torque model."""
        key = ("position", robust, duration, limit)
        if key not in self.memo:
            src = self.model.source
            here = Path(src.ref).parent if src is not None and src.kind == "file" else None
            pm = get_model(self.model.position_variant, here)  # a variant file sits beside its model
            pp = {n: self.params[n] for n in pm.param_names if n in self.params}

            def make(T: float) -> Profile:
                res = plan(pm, self.start, self.goal, T, robust, None, pp)
                if not res.success:
                    raise InfeasibleError(f"{pm.name} robust plan of {T:.3f} s failed: {res.message}")
                return retarget(res.profile(), self.model)

            if duration is None:
                assert limit is not None
                lo = self.torque_plan((), None, limit).duration
                self.memo[key] = _stretch(make, "torque", limit, lo)
            else:
                self.memo[key] = make(duration)
        return self.memo[key]


def build_commands(plans: _Plans, robust: tuple[str, ...] | Sequence[tuple[str, ...]], mode: str,
                   duration: float | None = None, effort_limit: float | None = None) -> list[Command]:
    """The commands compared in ``mode``: at equal ``duration``, or (``duration=None``) at equal peak effort.

    At equal duration the plans respect ``effort_limit`` (if any) and the
    shapers are convolved with the nominal plan of ``duration - shaper length``.
    At equal peak effort each command is the shortest whose peak effort in
    ``mode`` meets ``effort_limit``: the plans by the constrained shortest
    duration search, the shapers by stretching their base command.
    """
    model, start, goal, params = plans.model, plans.start, plans.goal, plans.params
    cmds = [Command("nominal", mode, plans.torque_plan((), duration, effort_limit), "minimum effort")]
    def add(name: str, make, note: str) -> None:  # type: ignore[no-untyped-def]
        try:
            cmds.append(Command(name, mode, make(), note))
        except InfeasibleError as exc:  # reported as a row without numbers, the others still compared
            cmds.append(Command(name, mode, None, f"no plan: {exc}"))

    for terms in _sets(robust):
        rname = ",".join(terms)
        if model.position_variant:
            add(f"robust {rname} (torque plan)", lambda: plans.torque_plan(terms, duration, effort_limit),
                f"robust terms {rname} with {model.name}: motor torque is the input")
            add(f"robust {rname} (position plan)", lambda: plans.position_plan(terms, duration, effort_limit),
                f"robust terms {rname} with {model.position_variant}: motor angle is imposed")
        else:
            add(f"robust {rname}", lambda: plans.torque_plan(terms, duration, effort_limit), f"robust terms {rname}")
    try:
        omega = natural_frequency(model, goal, params, mode)
    except PlanInputError as exc:
        return cmds + [Command(kind, mode, None, f"no shaper: {exc}") for kind in SHAPERS]
    for kind in SHAPERS:
        A, ts = shaper(kind, omega)
        design = f"designed at {omega:.4f} rad/s ({mode} mode)"
        if duration is not None:
            T0 = duration - float(ts[-1])
            if T0 <= 0.2:
                cmds.append(Command(kind, mode, None, f"does not fit: the {kind} shaper alone lasts "
                                                      f"{ts[-1]:.3f} s, {design}"))
                continue
            cmds.append(Command(kind, mode, shaped_profile(rigid_profile(model, start, goal, params, T0), A, ts),
                                f"{design}, base {T0:.3f} s"))
        else:
            assert effort_limit is not None
            prof = _stretch(lambda T0: shaped_profile(rigid_profile(model, start, goal, params, T0), A, ts),
                            mode, effort_limit, 0.01)
            cmds.append(Command(kind, mode, prof, f"{design}, base {prof.duration - ts[-1]:.3f} s"))
    return cmds


def _sets(robust: tuple[str, ...] | Sequence[tuple[str, ...]]) -> list[tuple[str, ...]]:
    """One robust method (a tuple of terms) or several."""
    if robust and isinstance(robust[0], str):
        return [tuple(robust)]  # type: ignore[arg-type]
    return [tuple(r) for r in robust]


def _excursions(prof: Profile) -> dict[str, float]:
    """Per joint: the largest ``|q_j(t) - q_j(goal)|`` of the planned move (the joint's own unit)."""
    model = prof.model
    x = prof.x(np.linspace(0.0, prof.duration, 2001))
    return {j.name: float(np.max(np.abs(x[:, model.state_index(j.position)] - prof.goal[model.state_index(j.position)])))
            for j in model.joints}


def compare_commands(commands: Sequence[Command], param: str, values: np.ndarray,
                     settle: float = 10.0) -> list[CommandMetrics]:
    """Residual energy and vibration of every command over ``values`` of ``param``.

    Parameters
    ----------
    commands : sequence of Command
    param : str
    values : ndarray, shape (N,)
        Plant values of ``param``.
    settle : float
        Settle window after ``tf`` (s).
    """
    out = []
    # one yardstick per joint for every command: the excursions of the nominal plan (or the first command)
    built = [c for c in commands if c.profile is not None]
    reference = next((c for c in built if c.name == "nominal"), built[0] if built else None)
    scale = {j: e for j, e in _excursions(reference.profile).items() if e > 0} if reference else {}
    for cmd in commands:
        nan = [math.nan] * len(values)
        if cmd.profile is None:
            out.append(CommandMetrics(cmd.name, cmd.mode, math.nan, math.nan, math.nan, list(map(float, values)),
                                      nan, nan, nan, math.nan, math.nan, math.nan, None, cmd.note))
            continue
        prof = cmd.profile
        nominal_value = prof.parameters[param]
        cache: dict[float, Residual] = {}

        def run(v: float) -> Residual:
            key = round(float(v), 12)
            if key not in cache:
                cache[key] = residual(prof, {param: float(v)}, cmd.mode, settle)
            return cache[key]

        runs = [run(v) for v in values]
        worst = max(runs, key=lambda r: r.residual_energy)
        peak, cost = _peak(prof, cmd.mode)
        peaks = np.array([max(r.peak.values()) for r in runs])
        relative = np.array([max(r.peak[j] / e for j, e in scale.items()) for r in runs]) if scale else peaks
        out.append(CommandMetrics(
            cmd.name, cmd.mode, prof.duration, peak, cost, list(map(float, values)),
            [r.residual_energy for r in runs], [max(r.peak_to_peak.values()) for r in runs], peaks.tolist(),
            worst.residual_energy, worst.parameters[param],
            max(max(r.peak_to_peak.values()) for r in runs),
            _insensitive(values, relative, INSENSITIVE, nominal_value), cmd.note))
    return out


def _insensitive(values: np.ndarray, level: np.ndarray, threshold: float,
                 center: float) -> tuple[float, float] | None:
    """Contiguous range around ``center`` where ``level < threshold`` (edges interpolated)."""
    ok = level < threshold
    i0 = int(np.argmin(np.abs(values - center)))
    if not ok[i0]:
        return None
    lo = i0
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    hi = i0
    while hi < len(values) - 1 and ok[hi + 1]:
        hi += 1

    def edge(a: int, b: int) -> float:  # a inside, b outside
        fa, fb = level[a] - threshold, level[b] - threshold
        return float(values[a] + (values[b] - values[a]) * fa / (fa - fb))

    left = float(values[0]) if lo == 0 else edge(lo, lo - 1)
    right = float(values[-1]) if hi == len(values) - 1 else edge(hi, hi + 1)
    return left, right


@dataclass
class Comparison:
    """All commands in one execution mode on one basis (equal duration or equal peak effort).

    Attributes
    ----------
    basis : {"equal duration", "equal peak"}
    target : float
        The common duration (s) or the common effort limit.
    metrics : list of CommandMetrics
    commands : list of Command
    """

    model: str
    param: str
    nominal_value: float
    mode: str
    basis: str
    target: float
    metrics: list[CommandMetrics]
    commands: list[Command] = field(repr=False, default_factory=list)

    @property
    def lo(self) -> float:
        """Lowest plant value of the requested range."""
        return float(min(self.metrics[0].values))

    @property
    def hi(self) -> float:
        """Highest plant value of the requested range."""
        return float(max(self.metrics[0].values))

    @property
    def range_text(self) -> str:
        """``k in [0.7, 1.3]``: the requested range, as every finding states it."""
        return f"{self.param} in [{self.lo:g}, {self.hi:g}]"

    def metric(self, name: str) -> CommandMetrics:
        return next(m for m in self.metrics if m.name == name)

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "param": self.param, "nominal_value": self.nominal_value,
                "range": [self.lo, self.hi], "mode": self.mode,
                "basis": self.basis, "target": self.target, "commands": [m.to_dict() for m in self.metrics]}


def _robust(m: CommandMetrics, c: Comparison) -> bool:
    """Robust in a mode: the insensitivity range covers the whole requested range."""
    return m.insensitivity is not None and m.insensitivity[0] <= c.lo + 1e-12 and m.insensitivity[1] >= c.hi - 1e-12


def _ins(m: CommandMetrics) -> str:
    return "none" if m.insensitivity is None else f"{m.insensitivity[0]:.3f}..{m.insensitivity[1]:.3f}"


def statements(comparisons: Sequence[Comparison]) -> list[str]:
    """Plain findings: which plans are robust in which execution mode, and how they stand against the shapers.

    Every finding is about the requested range (``Comparison.range_text``), with the numbers of the
    tables. A command is called robust in a mode when its 5 % insensitivity range (per joint, in its
    own unit) covers the whole requested range; every command that could be built gets that verdict in
    every mode compared.
    """
    out: list[str] = []
    by = {(c.basis, c.mode): c for c in comparisons}
    for (basis, mode), c in by.items():
        for m in c.metrics:
            if not m.name.startswith("robust") or not math.isfinite(m.worst_energy):
                continue
            for s in c.metrics:
                if s.name in SHAPERS and math.isfinite(s.worst_energy):
                    better = s.worst_energy / m.worst_energy if m.worst_energy > 0 else math.inf
                    verdict = "beats" if better > 1 else "loses to"
                    factor = max(better, 1 / better) if better > 0 else math.inf
                    out.append(f"{basis}, {mode} mode: {m.name} {verdict} {s.name} by {factor:.2f}x "
                               f"in worst-case residual energy over {c.range_text} ({m.worst_energy:.3g} vs "
                               f"{s.worst_energy:.3g}; {m.duration:.3f} s vs {s.duration:.3f} s)")
    for (basis, mode), c in by.items():
        for m in c.metrics:
            if not math.isfinite(m.worst_energy):
                out.append(f"{basis}, {mode} mode: {m.name} has no verdict: it could not be built ({m.note})")
                continue
            verdict = "robust" if _robust(m, c) else "NOT robust"
            out.append(f"{basis}, {mode} mode: {m.name} ({m.duration:.3f} s) is {verdict} over {c.range_text}: "
                       f"5 % insensitivity {_ins(m)}, worst-case residual energy {m.worst_energy:.3g} "
                       f"at {c.param} = {m.worst_at:g}")
    for basis in BASES:
        if (basis, "torque") not in by or (basis, "position") not in by:
            continue
        ct, cp = by[(basis, "torque")], by[(basis, "position")]
        for m in ct.metrics:
            mp = cp.metric(m.name)
            if m.name in SHAPERS or not (math.isfinite(m.worst_energy) and math.isfinite(mp.worst_energy)):
                continue
            rt, rp = _robust(m, ct), _robust(mp, cp)
            how = {(True, True): "robust in both modes", (False, False): "robust in neither mode",
                   (True, False): "robust in torque mode but NOT in position mode",
                   (False, True): "robust in position mode but NOT in torque mode"}[(rt, rp)]
            out.append(f"{basis}: {m.name} ({m.duration:.3f} s) is {how} over {ct.range_text}: 5 % insensitivity "
                       f"{_ins(m)} in torque mode, {_ins(mp)} in position mode; worst-case residual energy "
                       f"{m.worst_energy:.3g} and {mp.worst_energy:.3g}")
    return out


def run_comparison(model: Model, start: Sequence[float], goal: Sequence[float], params: dict[str, float],
                   param: str, values: np.ndarray, modes: Sequence[str],
                   robust: Sequence[str] | Sequence[tuple[str, ...]],
                   duration: float | None, effort_limit: float | None,
                   settle: float = 10.0) -> list[Comparison]:
    """Every command in every mode, at equal ``duration`` and (with ``effort_limit``) at equal peak effort.

    Parameters
    ----------
    model : Model
    start, goal : array_like, shape (n,)
        Rest states.
    params : dict of str to float
        Nominal (planning) parameter values.
    param : str
        Parameter swept on the plant.
    values : ndarray, shape (N,)
    modes : sequence of {"torque", "position"}
    robust : sequence of str, or of tuples of str
        Robustness terms of the robust plan (e.g. ``("k",)``), or of several
        robust plans (e.g. ``[("k",), ("k^2",), ("k@0.7", "k@1.3")]``).
    duration : float or None
        Common duration (s) of the equal-duration comparison; None skips it.
    effort_limit : float or None
        Effort limit of the plans, and the common peak of the equal-peak
        comparison; None skips that comparison.
    """
    model.param(param)
    if not robust:
        raise PlanInputError("compare needs at least one robust parameter")
    for terms in _sets(robust):
        parse_terms(model, terms)
    for mode in modes:
        if mode not in MODES:
            raise PlanInputError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or values.size < 2 or not np.isfinite(values).all():
        raise PlanInputError(f"parameter values must be >= 2 finite numbers, got {values!r}")
    for v in values:
        model.check_parameter(param, float(v), f"swept value of {param}")
    if duration is None and effort_limit is None:
        raise PlanInputError("compare needs a duration (equal duration) or an effort limit (equal peak), got neither")
    start_a, goal_a = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    plans = _Plans(model, start_a, goal_a, params)
    out = []
    for basis, dur in (("equal duration", duration), ("equal peak", None)):
        if (basis == "equal duration" and duration is None) or (basis == "equal peak" and effort_limit is None):
            continue
        for mode in modes:
            cmds = build_commands(plans, robust, mode, dur, effort_limit)
            metrics = compare_commands(cmds, param, values, settle)
            target = float(duration) if dur is not None else float(effort_limit)  # type: ignore[arg-type]
            out.append(Comparison(model.name, param, params[param], mode, basis, target, metrics, cmds))
    return out


def _num(x: float, fmt: str) -> str:
    return "—" if not math.isfinite(x) else format(x, fmt)


def to_markdown(comparisons: Sequence[Comparison], findings: Sequence[str], title: str = "") -> str:
    """The comparison as markdown: a summary table per basis and mode, the findings, the sweeps."""
    lines = [f"# {title or 'Robustness comparison'}", ""]
    for c in comparisons:
        what = f"{c.target:g} s" if c.basis == "equal duration" else f"peak effort {c.target:g}"
        lines += [f"## {c.model}, {c.mode} mode, {c.basis} ({what})", "",
                  f"Worst case over the requested range, {c.range_text}; "
                  f"insensitivity: {c.param} range where every joint's peak residual stays below "
                  f"{INSENSITIVE * 100:g} % of its largest excursion during the move (each in its own unit).", "",
                  "| command | duration [s] | peak effort | cost ∫u²/2 dt | worst residual energy | at "
                  f"{c.param} | worst p2p | insensitivity | width | note |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for m in c.metrics:
            ins = "none" if m.insensitivity is None else f"{m.insensitivity[0]:.3f} – {m.insensitivity[1]:.3f}"
            lines.append(f"| {m.name} | {_num(m.duration, '.3f')} | {_num(m.peak_effort, '.3f')} | "
                         f"{_num(m.cost, '.4g')} | {_num(m.worst_energy, '.3e')} | {_num(m.worst_at, '.3g')} | "
                         f"{_num(m.worst_peak_to_peak, '.4f')} | {ins} | {m.insensitivity_width:.3f} | {m.note} |")
        lines.append("")
    if findings:
        lines += ["## Findings", ""] + [f"- {f}" for f in findings] + [""]
    for c in comparisons:
        names = [m.name for m in c.metrics if m.duration == m.duration]
        lines += [f"### Residual energy / peak-to-peak across {c.param}: {c.mode} mode, {c.basis}", "",
                  f"| {c.param} | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
        rows = [m for m in c.metrics if m.duration == m.duration]
        for i, v in enumerate(c.metrics[0].values):
            lines.append(f"| {v:.4g} | " + " | ".join(
                f"{m.residual_energy[i]:.2e} / {m.peak_to_peak[i]:.4f}" for m in rows) + " |")
        lines.append("")
    return "\n".join(lines)
