"""The residual vibration's frequency and damping ratio after each recorded move, when the model is unknown.

For each joint, over ``window`` s after the move's end, the measured position less its mean:

1. Welch's power spectral density; its highest peak above DC gives the frequency ``f_psd`` and, from the
   half-power bandwidth, ``zeta ~ (f_2 - f_1) / (2 f_psd)``;
2. a damped-sinusoid fit ``q(t) = c + e^{-sigma t} (a cos w_d t + b sin w_d t)`` (scipy's ``curve_fit``,
   started at the PSD peak) refines them: the natural frequency ``w_n = sqrt(sigma^2 + w_d^2)`` and
   ``zeta = sigma / w_n``. Where the fit fails, the PSD's figures are kept.

:func:`map_to_parameter` maps a frequency to a model parameter when the model linearised at the goal (with
the plant's position loop in position mode) has one oscillatory mode: the parameter value whose mode has
that natural frequency (Brent's method over a factor of 20 either way).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..models.base import Model
from .identify import measured_until
from ..methods.minimax import _jacobians
from ..dynamics.modal import matrix_modes
from ..dynamics.rest import holding_input

__all__ = ["ResidualMode", "residual_modes", "map_to_parameter", "mode_frequencies", "MIN_PEAK_BIN"]

MIN_PEAK_BIN = 3
"""A PSD peak in a lower bin (fewer than about 3 periods in the window) is no frequency estimate."""

MIN_PERIODS = 1.5
"""A window holding fewer periods of the estimated frequency gives no estimate (a fit to less than a period
can put the frequency anywhere near the truth, and its damping at either sign)."""


@dataclass(frozen=True)
class ResidualMode:
    """One joint's residual vibration after a move: ``frequency`` (Hz, natural), ``damping`` (ratio)."""

    joint: str
    frequency: float
    damping: float
    method: str


def _psd_peak(t: np.ndarray, q: np.ndarray) -> tuple[float, float, int]:
    from scipy.signal import welch

    fs = 1.0 / float(np.median(np.diff(t)))
    nperseg = min(q.size, 1024)
    # zero-padded 8x: the peak (the fit's start) between the segment's own bins, which a short window has few of
    f, pxx = welch(q - q.mean(), fs=fs, nperseg=nperseg, nfft=8 * nperseg, detrend="linear")
    k = int(np.argmax(pxx[8:])) + 8
    half = pxx[k] / 2
    lo = k
    while lo > 0 and pxx[lo] > half:
        lo -= 1
    hi = k
    while hi < pxx.size - 1 and pxx[hi] > half:
        hi += 1
    return float(f[k]), float((f[hi] - f[lo]) / (2 * f[k])) if f[k] > 0 else math.nan, k // 8


def _damped_fit(t: np.ndarray, q: np.ndarray, f0: float) -> tuple[float, float] | None:
    from scipy.optimize import curve_fit

    # a drift of the rigid-body coordinate (a free plant's common angle, a cart) is a line under the ringing,
    # as the PSD's linear detrend assumes: without it the fit reads the drift as damping (the demo's link,
    # 1e-3 rad/s: a damping ratio of -0.019 instead of 0.0006, and 4 times the residual)
    def shape(tt: np.ndarray, c: float, drift: float, a: float, b: float, sigma: float, wd: float) -> np.ndarray:
        return np.asarray(c + drift * tt + np.exp(-sigma * tt) * (a * np.cos(wd * tt) + b * np.sin(wd * tt)))

    tt = t - t[0]
    amp = float(np.ptp(q)) / 2
    try:
        p, _ = curve_fit(shape, tt, q, p0=[float(q.mean()), 0.0, amp, 0.0, 0.01, 2 * math.pi * f0], maxfev=20000)
    except (RuntimeError, ValueError):
        return None
    sigma, wd = float(p[4]), abs(float(p[5]))
    wn = math.hypot(sigma, wd)
    if not (math.isfinite(wn) and wn > 0 and abs(wd - 2 * math.pi * f0) < 0.5 * 2 * math.pi * f0):
        return None
    return wn / (2 * math.pi), sigma / wn


def residual_modes(mv: Any, window: float) -> list[ResidualMode]:
    """The residual mode of each measured joint of a :class:`~robust_planner.analysis.report.RecordedMove`."""
    meas = mv.measured
    if not meas:
        return []

    t = np.asarray(meas["t"], dtype=float) - mv.start
    sel = (t >= mv.duration) & (t <= measured_until(mv, window))
    out = []
    for k, name in enumerate(meas["names"]):
        q = np.asarray(meas["positions"], dtype=float)[sel, k]
        if q.size < 16 or float(np.ptp(q)) <= 0:
            continue
        f0, z0, bins = _psd_peak(t[sel], q)
        fit = _damped_fit(t[sel], q, f0)
        if fit is not None and fit[1] < -0.005:  # a growing oscillation: not this window's residual vibration
            fit = None
        span = float(t[sel][-1] - t[sel][0])
        f = fit[0] if fit is not None else f0
        if span * f < MIN_PERIODS and (fit is not None or bins >= MIN_PEAK_BIN):
            out.append(ResidualMode(name, math.nan, math.nan, f"no frequency estimate: the {span:.1f} s of free "
                                    f"vibration hold {span * f:.2f} periods of {f:.3g} Hz (at least "
                                    f"{MIN_PERIODS:g} needed): record a longer settle_time"))
        elif fit is None and bins < MIN_PEAK_BIN:
            out.append(ResidualMode(name, math.nan, math.nan, f"no clear residual mode (the fit fails and the PSD "
                                                              f"peak is in bin {bins}: too little vibration, or "
                                                              "too short a window)"))
        elif fit is None:
            out.append(ResidualMode(name, f0, z0, "Welch PSD peak, half-power bandwidth"))
        else:
            out.append(ResidualMode(name, fit[0], fit[1], "damped-sinusoid fit from the Welch PSD peak"))
    return out


def mode_frequencies(model: Model, params: Mapping[str, float], goal: np.ndarray, loop: tuple[float, float] | None
                     ) -> np.ndarray:
    """Natural frequencies (Hz) of the oscillatory modes of ``model`` linearised at ``goal`` (with the position
    loop ``(kp, kd)`` closed on every actuated joint, when given), ascending."""

    u_h = np.nan_to_num(holding_input(model, goal, params)[0])
    A, B = _jacobians(model, goal, u_h, params)
    if loop is not None:
        K = np.zeros((B.shape[1], model.n))
        for act in model.actuated_joints:  # each actuated joint's loop closed by its own input
            K[model.effort_of(act), model.state_index(act.position)] = -loop[0]
            K[model.effort_of(act), model.state_index(act.velocity)] = -loop[1]
        A = A + B @ K
    return np.array([m.omega / (2 * math.pi) for m in matrix_modes(A)])  # the one mode analysis


def map_to_parameter(model: Model, mv: Any, name: str, params: Mapping[str, float], frequency: float) -> float | None:
    """The value of ``name`` whose single oscillatory mode has ``frequency`` (Hz), or None (no single mode,
    or no value within a factor of 20 of the nominal)."""
    from scipy.optimize import brentq

    settings = {**mv.plant_settings, **mv.plant_report}
    loop = (float(settings.get("kp", 400.0)), float(settings.get("kd", 40.0))) \
        if str(settings.get("mode", "position")) == "position" else None
    # the rest the plant settles at: the measured joint positions' mean after the move (model joint order)
    t = np.asarray(mv.measured["t"], dtype=float) - mv.start
    after = np.asarray(mv.measured["positions"], dtype=float)[t >= mv.duration]
    goal = np.zeros(model.n)
    for k, j in enumerate(model.joints):
        goal[model.state_index(j.position)] = float(after[:, k].mean()) if after.size else 0.0

    def miss(v: float) -> float:
        f = mode_frequencies(model, {**params, name: v}, goal, loop)
        return float(f[0]) - frequency if f.size == 1 else math.nan

    p0 = float(params[name])
    grid = p0 * np.logspace(-math.log10(20), math.log10(20), 41)
    vals = [miss(float(v)) for v in grid]
    for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
        if math.isfinite(fa) and math.isfinite(fb) and fa * fb <= 0:
            return float(brentq(miss, float(a), float(b), xtol=1e-12 * p0))
    return None
