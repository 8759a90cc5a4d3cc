"""CasADi functions compiled to C: the integrator steps the direct methods call 10^4-10^6 times per plan.

CasADi evaluates an SX function on its virtual machine, one instruction at a time. For the RK4 step of the
direct methods (:mod:`robust_planner.methods.minimax`, :mod:`robust_planner.methods.direct`) that is most of a
worst-case plan: its copies' linearisations and its re-simulations evaluate the step and its Jacobian at every
substep of every copy. :func:`compiled` turns such a function into C with CasADi's code generator (the function
and, for derivatives, its Jacobian ``jac_<name>``, which CasADi's ``external`` uses for forward and reverse
directional derivatives), builds it with gcc and loads it with ``casadi.external``; the shared library is kept
in the derived-code cache like the collocation kernels (:func:`robust_planner.dynamics.kernel.library`), so a
second process builds nothing. The double-pendulum crane's step: 6x faster, its Jacobian through a 400-step
chain 14x (benchmarks/bench_double_pendulum.py).

The results are CasADi's own to rounding (the generated code evaluates the same expression graph); with
compiled kernels off (``ROBUST_PLANNER_KERNELS=python``), without gcc or when the build fails, the function
itself is used.
"""
from __future__ import annotations

import hashlib
import threading
from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics import kernel
from ..util import timing

__all__ = ["compiled", "CODE_VERSION", "OPTIMISATION"]

CODE_VERSION = 1
"""Part of a library's cache key: raise it when the way the code is generated or built changes."""
OPTIMISATION = "-O2"
"""gcc's level for the generated steps (the double-pendulum crane's step with its Jacobian, 120 kB of C: 1.2 s
to build at -O2, which runs it twice as fast as -O1)."""

_built: dict[str, Any] = {}
_lock = threading.Lock()


def compiled(fn: Any, derivatives: bool = True) -> Any:
    """``fn`` (a CasADi SX ``Function``) as a compiled ``external`` of the same name, inputs and outputs.

    Parameters
    ----------
    fn : casadi.Function
        An SX function (its expression graph is what the code generator prints).
    derivatives : bool
        Generate its Jacobian too, so that CasADi can differentiate the compiled function (first derivatives
        only: a graph that needs second derivatives of it cannot be built on the result).

    Returns
    -------
    casadi.Function
        The compiled function, or ``fn`` itself when kernels are off or the build fails.
    """
    if not kernel.enabled() or not fn.is_a("SXFunction"):
        return fn
    import casadi as ca

    gen = ca.CodeGenerator(fn.name(), {"with_header": False})
    gen.add(fn)
    if derivatives:
        gen.add(fn.jacobian())
    text = gen.dump()
    version = str(getattr(ca, "__version__", ""))
    digest = hashlib.sha256(f"robust_planner.casadi/{CODE_VERSION}\0{version}\0{OPTIMISATION}\0{text}".encode()
                            ).hexdigest()
    with _lock:
        if digest not in _built:
            with timing.phase("compilation"):
                lib = kernel.library(text, digest, OPTIMISATION, load=lambda path: _external(fn, path))
            _built[digest] = fn if lib is None else lib
        return _built[digest]


def _external(fn: Any, path: Path) -> Any:
    """The library at ``path`` as CasADi's ``external`` named like ``fn``, checked against ``fn`` at one point;
    None when it does not load or disagrees (a damaged or foreign file)."""
    import casadi as ca

    try:
        ext = ca.external(fn.name(), str(path))
    except RuntimeError:
        return None
    if ext.n_in() != fn.n_in() or ext.n_out() != fn.n_out():
        return None
    point = [np.linspace(0.1, 0.9, fn.numel_in(i)).reshape(fn.size_in(i), order="F") for i in range(fn.n_in())]
    want, got = fn.call(point), ext.call(point)
    for a, b in zip(want, got):
        if not np.allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-300, equal_nan=True):
            return None
    return ext
