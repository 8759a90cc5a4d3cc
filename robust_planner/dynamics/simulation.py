"""Open-loop simulation of a model driven by an input function: the independent integrator of every validation.

The plans are checked by integrating their input on the model with an integrator that shares nothing with the
method that made them (DOP853, tight tolerances), restarted where the input jumps.
"""
from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["input_segments", "simulate_input", "RTOL", "ATOL"]

RTOL = 1e-11
"""Relative tolerance of :func:`simulate_input`."""
ATOL = 1e-13
"""Absolute tolerance of :func:`simulate_input`."""


def input_segments(t_span: tuple[float, float], breakpoints: Sequence[float] = ()
                   ) -> list[tuple[float, float, float, float]]:
    """``(a, b, lo, hi)`` for each piece of ``t_span`` between ``breakpoints`` (where the input jumps): an
    integrator restarts at ``a`` and reads the input at times clipped to ``[lo, hi]``, ``1e-9`` of the
    piece inside its ends, so that a jump is taken from the correct side (``[a, b]`` itself without
    breakpoints)."""
    edges = sorted({t_span[0], t_span[1], *[b for b in breakpoints if t_span[0] < b < t_span[1]]})
    if len(edges) == 2:
        return [(edges[0], edges[1], edges[0], edges[1])]
    return [(a, b, a + 1e-9 * (b - a), b - 1e-9 * (b - a)) for a, b in zip(edges[:-1], edges[1:])]


def simulate_input(
    model_F: Callable[..., np.ndarray],
    x0: np.ndarray,
    u_of_t: Callable[[float], np.ndarray],
    p: np.ndarray,
    t_span: tuple[float, float],
    t_eval: np.ndarray | None = None,
    breakpoints: Sequence[float] = (),
) -> Any:
    """Integrate ``dz/dt = F(z, u(t), p)`` (DOP853, :data:`RTOL`, :data:`ATOL`), restarting at ``breakpoints``.

    Between two breakpoints the input is read strictly inside the segment (:func:`input_segments`), so
    that a jump at a breakpoint is taken from the correct side. Returns ``z`` at the end
    of ``t_span`` and, with ``t_eval``, the times and states there (each time once).
    """
    z = np.asarray(x0, dtype=float)
    ts, zs = [], []
    for a, b, lo, hi in input_segments(t_span, breakpoints):
        # each sample time once: the first segment closed, the others open at their start
        te = None if t_eval is None else t_eval[((t_eval >= a) if a == t_span[0] else (t_eval > a)) & (t_eval <= b)]
        sol = solve_ivp(lambda t, zz: model_F(zz, u_of_t(min(max(t, lo), hi)), p), (a, b), z, method="DOP853",
                        rtol=RTOL, atol=ATOL, dense_output=te is not None)
        if not sol.success:
            raise RuntimeError(f"integration failed on [{a}, {b}]: {sol.message}")
        z = sol.y[:, -1]  # at b
        if te is not None:
            ts.append(te)
            zs.append(sol.sol(te) if te.size else np.zeros((z.size, 0)))
    return z, (np.concatenate(ts) if ts else None), (np.hstack(zs) if zs else None)
