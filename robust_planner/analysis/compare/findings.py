"""Metrics of each command over the parameter range, and the findings that say what they show."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ...methods.evaluation import residuals
from ...dynamics.profile import Profile

from ...methods.shapers import SHAPERS
from .commands import Command, _peak, BASES
from ...util.budget import progress

INSENSITIVE = 0.05  # insensitivity: every joint's residual peak below 5 % of its excursion during the move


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
    scale = {j: e for j, e in _excursions(reference.profile).items() if e > 0} \
        if reference is not None and reference.profile is not None else {}

    for cmd in progress(commands, len(commands), f"commands over {param}"):
        nan = [math.nan] * len(values)
        if cmd.profile is None:
            out.append(CommandMetrics(cmd.name, cmd.mode, math.nan, math.nan, math.nan, list(map(float, values)),
                                      nan, nan, nan, math.nan, math.nan, math.nan, None, cmd.note))
            continue
        prof = cmd.profile
        nominal_value = prof.parameters[param]
        keys = [round(float(v), 12) for v in values]  # each plant once, all of them in one integration
        distinct = list(dict.fromkeys(keys))
        once = dict(zip(distinct, residuals(prof, [{param: k} for k in distinct], cmd.mode, settle)))
        runs = [once[k] for k in keys]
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
    modes: list[str] = field(default_factory=list)
    """The nominal plant's oscillatory modes in ``mode`` (:meth:`robust_planner.dynamics.modal.Mode.text`), slowest first."""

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
                "basis": self.basis, "target": self.target, "modes": self.modes, "commands": [m.to_dict() for m in self.metrics]}


def _robust(m: CommandMetrics, c: Comparison) -> bool:
    """Robust in a mode: the insensitivity range covers the whole requested range."""
    return m.insensitivity is not None and m.insensitivity[0] <= c.lo + 1e-12 and m.insensitivity[1] >= c.hi - 1e-12


def _ins(m: CommandMetrics) -> str:
    return "none" if m.insensitivity is None else f"{m.insensitivity[0]:.3f}..{m.insensitivity[1]:.3f}"


def _coverage(c: Comparison) -> str:
    """Which modes the commands cover: the shapers the linearised plant's, the plans the full model's."""
    if not c.modes:
        return (f"{c.basis}, {c.mode} mode: the linearised plant has no oscillatory mode, so no shaper was "
                "designed; the plans act on the full model")
    n = len(c.modes)
    return (f"{c.basis}, {c.mode} mode: the linearised plant has {n} oscillatory mode{'s' if n > 1 else ''} "
            f"({'; '.join(c.modes)}); every shaper is designed for {'all of them, one shaper per mode convolved' if n > 1 else 'it'}; "
            "the plans are optimised on the full model, so their residual covers every mode")


def statements(comparisons: Sequence[Comparison]) -> list[str]:
    """Plain findings: which plans are robust in which execution mode, and how they stand against the shapers.

    Every finding is about the requested range (``Comparison.range_text``), with the numbers of the
    tables. A command is called robust in a mode when its 5 % insensitivity range (per joint, in its
    own unit) covers the whole requested range; every command that could be built gets that verdict in
    every mode compared.
    """
    out: list[str] = []
    by = {(c.basis, c.mode): c for c in comparisons}
    out += [_coverage(c) for c in comparisons]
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
