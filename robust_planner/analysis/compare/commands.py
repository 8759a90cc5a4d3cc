"""The commands compared: nominal and robust plans, shaped commands, at equal duration or equal peak."""
from __future__ import annotations

import math
from pathlib import Path
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ...errors import InfeasibleError, PlanInputError
from ...methods.evaluation import simulate
from ...models import get_model
from ...models.base import Model
from ...methods.search import Bracket, shortest
from ...dynamics.profile import Profile
from ...methods.planning import AUTO, PlanRequest, plan
from ...methods.limits import NO_LIMITS, JointLimits, LimitUse, limit_use

from ...dynamics.modal import Mode, mode_samples, modes
from ...methods.shapers import SHAPERS, SI_VTOL, convolve, retarget, rigid_profile, shaped_profile, shaper

BASES = ("equal duration", "equal peak")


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


def effort_trace(profile: Profile, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """Effort of executing ``profile`` on the nominal plant in ``mode`` over ``[0, tf]``.

    In torque mode the effort is the command itself (sampled every 0.25 ms);
    in position mode it is what the ideal drive applies, from a simulation.

    Returns
    -------
    t : ndarray, shape (K,)
        Times (s).
    u : ndarray, shape (K,) or (K, n_e)
        The effort (model units); one column per effort input when the model has several.
    """
    idx = list(profile.model.effort_indices) if len(profile.model.effort_inputs) > 1 else profile.model.effort_index
    if mode == "torque":
        t = np.linspace(0.0, profile.duration, int(math.ceil(profile.duration / 2.5e-4)) + 1)
        return t, profile.u_many(t)[:, idx]
    r = simulate(profile, None, mode, settle=1e-3, n_samples=8001)
    move = r.t <= profile.duration
    return r.t[move], r.inputs[move][:, idx]


def _peak(profile: Profile, mode: str) -> tuple[float, float]:
    """Peak effort (of every effort input) and cost ``int sum_e u_e^2/2 dt`` of executing ``profile`` on the
    nominal plant in ``mode``."""
    t, u = effort_trace(profile, mode)
    u2 = u**2 if u.ndim == 1 else np.sum(u**2, axis=1)
    return float(np.max(np.abs(u))), float(np.trapezoid(0.5 * u2, t))


def _stretch(make: Callable[[float], Profile], mode: str, limit: float, t_lo: float) -> Profile:
    """Shortest ``T >= t_lo`` (to 1 ms) at which ``make(T)``'s peak effort in ``mode`` is ``<= limit``.

    The peak of a minimum-effort command falls monotonically with its duration.
    """
    def probe(T: float) -> tuple[bool, Profile]:
        cmd = make(T)
        return _peak(cmd, mode)[0] <= limit * (1 + 1e-9), cmd

    found = shortest(probe, max(2 * t_lo, 0.5), Bracket(1e-3, 120.0, grow=1.5), lo=t_lo)
    if found.value is None:
        raise InfeasibleError(f"no command meets effort limit {limit:g} within 120 s")
    return found.value


LIMIT_SLACK = 1e-3
"""A command breaks a limit when its peak use on the nominal plant exceeds the limit by more than this fraction
(the plans meet theirs on their own 1 ms grid; this check re-simulates on another)."""


def broken_limits(profile: Profile, mode: str, limits: JointLimits) -> list[LimitUse]:
    """The joint limits (``max_effort`` included) that executing ``profile`` in ``mode`` on the nominal plant
    breaks, each with its peak: the states of a re-simulation over the move and 1 s after it, the efforts
    the plant receives (in position mode the ideal drive's), their rates by finite differences."""
    if not limits:
        return []
    model = profile.model
    r = simulate(profile, None, mode, settle=1.0, n_samples=2001)
    u = r.inputs
    du = np.gradient(u, r.t, axis=0) if len(r.t) > 1 else np.zeros_like(u)
    p = np.array([float(profile.parameters[n]) for n in model.param_names])
    return [use for use in limit_use(model, limits, r.states, u, du, p, limits.input_bounds or None)
            if use.use > 1 + LIMIT_SLACK]


def limits_note(broken: Sequence[LimitUse]) -> str:
    """One line naming each broken limit and its peak, for the command's row."""
    return "breaks a joint limit: " + "; ".join(f"{b.bound} (peak {b.peak:.4g}, {100 * b.use:.0f} %)"
                                                for b in broken)


class _Plans:
    """Plans shared between the execution modes (a robust search costs seconds); every plan meets ``limits``."""

    def __init__(self, model: Model, start, goal, params: dict[str, float], limits: JointLimits = NO_LIMITS) -> None:
        self.model, self.start, self.goal, self.params, self.limits = model, start, goal, params, limits
        self.memo: dict[tuple, Profile] = {}

    def torque_plan(self, robust: tuple[str, ...], duration: float | None, limit: float | None) -> Profile:
        key = ("torque", robust, duration, limit)
        if key not in self.memo:
            assert duration is not None or limit is not None
            res = plan(PlanRequest(self.model, self.start, self.goal, AUTO if duration is None else duration, robust,
                                   self.limits.effort_limit(limit), self.params, self.limits or None))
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
                res = plan(PlanRequest(pm, self.start, self.goal, T, robust, None, pp))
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


def build_commands(plans: _Plans, robust: Sequence[str] | Sequence[tuple[str, ...]], mode: str,
                   duration: float | None = None, effort_limit: float | None = None,
                   design_range: tuple[str, float, float] | None = None) -> list[Command]:
    """The commands compared in ``mode``: at equal ``duration``, or (``duration=None``) at equal peak effort.

    The SI shaper is designed for the frequency band that ``design_range`` (parameter, low, high)
    implies (default: the mode's frequency +- 20 %).

    At equal duration the plans respect ``effort_limit`` (if any) and the
    shapers are convolved with the nominal plan of ``duration - shaper length``.
    At equal peak effort each command is the shortest whose peak effort in
    ``mode`` meets ``effort_limit``: the plans by the constrained shortest
    duration search, the shapers by stretching their base command.

    The plans meet ``plans.limits`` (the config's joint limits) as constraints; every command is then
    re-simulated on the nominal plant in ``mode`` and one that breaks a limit (:func:`broken_limits`) is a
    row without numbers whose note names the limit and its peak, as a shaper that does not fit is.
    """
    return [_within_limits(c, plans.limits) for c in _commands(plans, robust, mode, duration, effort_limit,
                                                                design_range)]


def _within_limits(cmd: Command, limits: JointLimits) -> Command:
    """``cmd``, or a row without numbers saying which limit it breaks."""
    if cmd.profile is None:
        return cmd
    broken = broken_limits(cmd.profile, cmd.mode, limits)
    return Command(cmd.name, cmd.mode, None, f"{limits_note(broken)}; {cmd.note}") if broken else cmd


def _commands(plans: _Plans, robust: Sequence[str] | Sequence[tuple[str, ...]], mode: str,
              duration: float | None, effort_limit: float | None,
              design_range: tuple[str, float, float] | None) -> list[Command]:
    """The commands of :func:`build_commands`, before the limits are checked."""
    model, start, goal, params = plans.model, plans.start, plans.goal, plans.params
    cmds = [Command("nominal", mode, plans.torque_plan((), duration, effort_limit), "minimum effort")]
    def add(name: str, make, note: str) -> None:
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
        designs = shaper_designs(model, goal, params, mode, design_range)
    except PlanInputError as exc:
        return cmds + [Command(kind, mode, None, f"no shaper: {exc}") for kind in SHAPERS]
    for kind, (A, ts, design) in designs.items():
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


def shaper_designs(model: Model, goal, params: dict[str, float], mode: str,
                   design_range: tuple[str, float, float] | None) -> dict[str, tuple[np.ndarray, np.ndarray, str]]:
    """Each of :data:`SHAPERS` for every oscillatory mode of the plant in ``mode``, convolved.

    ZV to 3-hump EI are designed at each mode's nominal frequency and damping ratio; SI covers each
    mode's frequencies and damping ratios over ``design_range`` (parameter, low, high; default: the
    nominal mode's frequency +- 20 %). Returns, by shaper, its amplitudes, times (s) and a note naming
    the modes it covers.
    """
    found = modes(model, goal, params, mode)
    if design_range is not None:  # a mode that the whole range damps out (zeta >= 1) keeps its nominal design
        samples = [pts or [m] for m, pts in zip(found, mode_samples(model, goal, params, mode, design_range))]
    else:
        samples = [[Mode(float(w), m.zeta) for w in np.linspace(0.8 * m.omega, 1.2 * m.omega, 60)] for m in found]
    covered = "; ".join(m.text() for m in found)
    where = f"{len(found)} modes: " if len(found) > 1 else ""
    bands = [(min(x.omega for x in pts), max(x.omega for x in pts)) for pts in samples]
    zetas = [(min(x.zeta for x in pts), max(x.zeta for x in pts)) for pts in samples]
    out = {}
    for kind in SHAPERS:
        if kind == "SI":
            A, ts = convolve([shaper(kind, m.omega, SI_VTOL, band=b, points=pts)
                              for m, b, pts in zip(found, bands, samples)])
            text = "; ".join(f"{lo:.4f}-{hi:.4f} rad/s" + (f", zeta {z0:.3g}-{z1:.3g}" if z1 > 0 else "")
                             for (lo, hi), (z0, z1) in zip(bands, zetas))
            out[kind] = (A, ts, f"designed for {where}{text}, V <= {SI_VTOL:g} ({mode} mode, {ts.size} impulses)")
        else:
            A, ts = convolve([shaper(kind, m.omega, zeta=m.zeta) for m in found])
            out[kind] = (A, ts, f"designed at {where}{covered} ({mode} mode)")
    return out


def _sets(robust: Sequence[str] | Sequence[tuple[str, ...]]) -> list[tuple[str, ...]]:
    """One robust method (a tuple of terms) or several."""
    if robust and isinstance(robust[0], str):
        return [tuple(str(t) for t in robust)]
    return [tuple(r) for r in robust]
