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

__all__ = ["compiled", "optimisation_of", "CODE_VERSION", "LONG_SOURCE"]

CODE_VERSION = 1
"""Part of a library's cache key: raise it when the way the code is generated or built changes."""
LONG_SOURCE = 300_000
"""(characters) Generated code up to this long is built at -O2, longer code at -O1 (:func:`optimisation_of`)."""


def optimisation_of(text: str) -> str:
    """gcc's level for the generated C ``text``: -O2 up to :data:`LONG_SOURCE` characters (the double-pendulum
    crane's RK4 step with its Jacobian, 120 kB: 1.2 s to build, twice as fast as at -O1), -O1 above (its step
    with the sensitivities to L2, 1.1 MB: 6.6 s against 12.2 s at -O2, and as fast; -O0 would build in 2.5 s
    and run 6 times slower)."""
    return "-O2" if len(text) <= LONG_SOURCE else "-O1"

_built: dict[str, Any] = {}
_lock = threading.Lock()


def compiled(fn: Any, derivatives: int = 1) -> Any:
    """``fn`` (a CasADi SX ``Function``) as a compiled ``external`` of the same name, inputs and outputs.

    Parameters
    ----------
    fn : casadi.Function
        An SX function (its expression graph is what the code generator prints).
    derivatives : int
        The order of derivatives CasADi can take of the result: 0 the function alone, 1 with its Jacobian
        (``jac_<name>``: first derivatives, e.g. a Jacobian through a chain of steps), 2 with the Jacobian's
        Jacobian too (``jac_jac_<name>``: the exact Hessian of an NLP on it). A graph that needs a higher order
        cannot be built on the result.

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
    order = fn
    for _ in range(derivatives):
        order = order.jacobian()
        gen.add(order)
    text = gen.dump()
    version, level = str(getattr(ca, "__version__", "")), optimisation_of(text)
    digest = hashlib.sha256(f"robust_planner.casadi/{CODE_VERSION}\0{version}\0{level}\0{text}".encode()).hexdigest()
    with _lock:
        if digest not in _built:
            with timing.phase("compilation"):
                lib = kernel.library(text, digest, level, load=lambda path: _external(fn, path))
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
