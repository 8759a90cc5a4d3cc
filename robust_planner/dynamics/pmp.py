"""Pontryagin conditions of the robust minimum-effort problem.

Problem (paper eq. 16, on the augmented state ``z = [x; S]`` of
:mod:`robust_planner.dynamics.sensitivity`):

.. math::
    \\min_u J = \\int_0^{t_f} \\tfrac12 u^T R u \\, dt
    \\quad\\text{s.t.}\\quad \\dot z = F(z, u, p),\\ z(0) = z_0,\\ z(t_f) = z_f,
    \\ |u_e| \\le \\gamma_e,

where ``u_e`` runs over the model's effort inputs, each with its own bound ``gamma_e``, and
``R = diag(r_i)`` holds its input weights (the identity unless the model declares ``input_weights``). With costates ``lambda`` (same
size as ``z``) the Hamiltonian is ``H = u^T R u / 2 + lambda^T F``. Because
``F`` is affine in ``u``, ``dH/du = 0`` has the unique solution
``u_free = -R^{-1} (dF/du)^T lambda``; the effort limit replaces each effort component
by the smooth saturation of eq. 29 (``H`` is separable in the inputs),

.. math:: \\mathrm{SAT}(s, \\gamma, \\nu) = \\frac{\\gamma}{2}\\left(
          \\sqrt{\\nu + (s/\\gamma + 1)^2} - \\sqrt{\\nu + (s/\\gamma - 1)^2}\\right),

with ``gamma = gamma_e``, which tends to the exact minimiser of ``H`` over ``|u_e| <= gamma_e``
(``sat(s)``; a box, because ``H`` is separable) as ``nu -> 0``. The canonical system is

.. math:: \\dot z = F(z, u^*, p), \\qquad
          \\dot\\lambda = -\\left.\\frac{\\partial H}{\\partial z}\\right|_{u = u^*}

(the partial derivative at fixed ``u`` equals the total derivative of the
minimised Hamiltonian: envelope theorem). Everything, including the Jacobian
of this right-hand side with the chain rule through ``u*``, is derived here
symbolically and compiled with :func:`robust_planner.dynamics.codegen.vectorize`.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence

import numpy as np
import symengine as se
import sympy as sp

from . import derived_cache
from .codegen import compile_source, source_of, vectorize
from ..errors import ModelError
from ..models.base import Model
from ..util import timing
from ..util.budget import model_budget
from .sensitivity import AugmentedSystem, augment

__all__ = ["PMPSystem", "ModelFunctions", "derive", "nominal", "generate", "FUNCTIONS", "sat_smooth", "GAMMA", "NU",
           "gamma_symbols"]

GAMMA, NU = sp.symbols("gamma nu", positive=True)


def gamma_symbols(model: Model) -> tuple[sp.Symbol, ...]:
    """The effort bounds of the saturation, one per effort input: ``(gamma,)`` for a model with one effort input,
    ``(gamma_0, gamma_1, ...)`` otherwise. The runtime constants are ``c = [*gammas, nu]``
    (:func:`robust_planner.methods.effort.controls`)."""
    if len(model.effort_inputs) == 1:
        return (GAMMA,)
    return tuple(sp.Symbol(f"gamma_{i}", positive=True) for i in range(len(model.effort_inputs)))

ArrayFun = Callable[..., np.ndarray]


def sat_smooth(s: Any, gamma: Any, nu: Any) -> Any:
    """Smooth saturation of eq. 29 (works on sympy and symengine expressions and numpy arrays)."""
    sqrt = sp.sqrt if isinstance(s, sp.Basic) else se.sqrt if isinstance(s, se.Basic) else np.sqrt
    return gamma / 2 * (sqrt(nu + (s / gamma + 1) ** 2) - sqrt(nu + (s / gamma - 1) ** 2))


@dataclass(frozen=True)
class PMPSystem:
    """Compiled canonical system of one (model, robust set, constrained) triple.

    All functions are vectorised over a mesh of ``M`` points. ``p`` is the
    full parameter vector of the model (shape (n_p,)), ``c = [gamma_1 .. gamma_ne, nu]`` (:func:`gamma_symbols`).

    Attributes
    ----------
    aug : AugmentedSystem
    constrained : bool
        Whether the effort input is saturated.
    hamiltonian : sympy.Expr
        ``H(z, lambda, u)`` (derived when asked for).
    u_star : sympy.Matrix, shape (n_u, 1)
        Optimal control in ``(z, lambda, gamma, nu)`` (derived when asked for).
    rhs : callable
        ``rhs(y, p, c) -> dy/dt``, ``y`` of shape ``(2N, M)``.
    jac : callable
        ``jac(y, p, c) -> d(dy/dt)/dy``, shape ``(2N, 2N, M)``.
    control : callable
        ``control(y, p, c) -> u*``, shape ``(n_u, M)``.
    control_free : callable
        ``control_free(y, p, c) -> -(dF/du)^T lambda`` before saturation,
        shape ``(n_u, M)`` (locates the switching times of the limit).
    F : callable
        ``F(z, u, p) -> dz/dt``, shape ``(N, M)``: augmented dynamics for a
        given input (forward simulation of sensitivities).
    F_z, F_u : callable
        Jacobians of ``F``: shapes ``(N, N, M)`` and ``(N, n_u, M)``.
    """

    aug: AugmentedSystem
    constrained: bool
    rhs: ArrayFun
    jac: ArrayFun
    control: ArrayFun
    control_free: ArrayFun
    F: ArrayFun
    F_z: ArrayFun
    F_u: ArrayFun
    kernel: Any = None
    """The compiled library of these functions (:class:`robust_planner.dynamics.kernel.Kernel`: they are its
    C versions then), or None (numpy: no gcc, or ``ROBUST_PLANNER_KERNELS=python``)."""

    @property
    def hamiltonian(self) -> sp.Expr:
        return _symbolic(self.aug, self.constrained)[0]

    @property
    def u_star(self) -> sp.Matrix:
        return _symbolic(self.aug, self.constrained)[2]

    @property
    def N(self) -> int:
        return self.aug.N


_cache: dict[tuple[int, tuple[str, ...], bool], tuple[Model, PMPSystem]] = {}
_lock = threading.RLock()  # re-entered: derive() builds a kernel with nominal()'s F


def derive(model: Model, robust: Sequence[str] = (), constrained: bool = False) -> PMPSystem:
    """Derive and compile the canonical system; cached per model and robust set.

    A second call with the same model, robust parameters and ``constrained``
    flag returns the cached :class:`PMPSystem` and does no symbolic work.
    Parameter values, ``gamma`` and ``nu`` are runtime arguments, so they do
    not invalidate the cache.
    """
    key = (id(model), tuple(robust), bool(constrained))
    with _lock:
        hit = _cache.get(key)
        if hit is not None and hit[0] is model:
            return hit[1]
        system = _compiled(_derive(model, tuple(robust), bool(constrained)))
        _cache[key] = (model, system)
        return system


def _compiled(system: PMPSystem) -> PMPSystem:
    """``system`` with its functions in C (:mod:`robust_planner.dynamics.kernel`), when a kernel can be had."""
    from .kernel import build  # the kernel module knows nothing of this one

    python = {name: getattr(system, name) for name in FUNCTIONS}
    with timing.phase("compilation"):
        compiled = build({name: source_of(fun) for name, fun in python.items()}, source_of(nominal(system.aug.model).F))
    if compiled is None:
        return system
    functions: dict[str, Any] = {name: compiled.function(name, fun) for name, fun in python.items()}
    return replace(system, kernel=compiled, **functions)


@dataclass(frozen=True)
class ModelFunctions:
    """The model's own dynamics, generated without its canonical system: what a simulation, a holding input
    or a linearisation needs. ``F(x, u, p)`` (shape (n,) + M), ``F_z`` ((n, n) + M), ``F_u`` ((n, n_u) + M);
    ``aug`` is the model without robustness terms (``aug.model`` the model)."""

    aug: AugmentedSystem
    F: ArrayFun
    F_z: ArrayFun
    F_u: ArrayFun

    @property
    def N(self) -> int:
        return self.aug.N


_nominal_cache: dict[int, tuple[Model, ModelFunctions]] = {}


def nominal(model: Model) -> ModelFunctions:
    """The model's dynamics in numpy (cached per model): a Jacobian of ``f``, not the canonical system of
    :func:`derive` with its Hessians (seconds for a crane). Their callers evaluate them at one point at a time
    or once on a grid, where numpy is as fast as C, so they get no kernel of their own; the source of ``F`` is
    the one each system's kernel validates with."""
    with _lock:
        hit = _nominal_cache.get(id(model))
        if hit is not None and hit[0] is model:
            return hit[1]
        with timing.phase("derivation"):
            aug = augment(model, ())
            groups = (aug.z, model.inputs, model.params)
            f = sp.Matrix(aug.F)
            fs = [se.sympify(e) for e in aug.F]  # the Jacobians in symengine: sympy's took 0.6 s of an arm's plan
            zs, us = [se.Symbol(s.name) for s in aug.z], [se.Symbol(s.name) for s in model.inputs]
            fns = ModelFunctions(aug, vectorize(groups, f, "F"),
                                 vectorize(groups, se.DenseMatrix([[e.diff(v) for v in zs] for e in fs]), "F_z",
                                           matrix=True),
                                 vectorize(groups, se.DenseMatrix([[e.diff(v) for v in us] for e in fs]), "F_u",
                                           matrix=True))
        _nominal_cache[id(model)] = (model, fns)
        return fns


FUNCTIONS = ("rhs", "jac", "control", "control_free", "F", "F_z", "F_u")


def _derive(model: Model, robust: tuple[str, ...], constrained: bool) -> PMPSystem:
    """The compiled system, from the derived-code cache when it has it (:mod:`robust_planner.dynamics.derived_cache`)."""
    with model_budget(f"deriving model {model.name!r} robust to {','.join(robust) or 'nothing'}"), \
            timing.phase("derivation"):
        aug = augment(model, robust)
    digest = derived_cache.key(model, robust, constrained)
    sources = derived_cache.load(digest)
    if sources is not None and set(sources) == set(FUNCTIONS):
        try:
            funcs = {name: compile_source(src, name, (0, 0)) for name, src in sources.items()}
            return PMPSystem(aug=aug, constrained=constrained, **funcs)
        except SyntaxError:  # a damaged entry: derive again
            pass
    with model_budget(f"deriving model {model.name!r} robust to {','.join(robust) or 'nothing'}"), \
            timing.phase("derivation"):
        system = generate(aug, constrained)
    derived_cache.store(digest, {name: source_of(getattr(system, name)) for name in FUNCTIONS}, model.name)
    return system


def _symbolic(aug: AugmentedSystem, constrained: bool) -> tuple[sp.Expr, sp.Matrix, sp.Matrix]:
    """``H``, ``u_free`` and ``u*`` of the augmented system."""
    model = aug.model
    lam = sp.Matrix([sp.Symbol(f"lam_{i}", real=True) for i in range(aug.N)])
    u = sp.Matrix(model.inputs)
    r = model.weights
    R = sp.diag(*[sp.Float(ri) if ri != 1.0 else sp.S.One for ri in r])
    H = (u.T * R * u)[0] / 2 + (lam.T * aug.F)[0]
    G = aug.F.jacobian(u)
    if not (G.free_symbols & set(model.inputs)):
        # affine in u (the models' contract): dH/du = R u + G^T lam = 0 has the one solution u = -R^-1 G^T lam
        u_free = -(G.T * lam)
        if any(ri != 1.0 for ri in r):
            u_free = sp.Matrix([u_free[i] / sp.Float(ri) for i, ri in enumerate(r)])
    else:
        grad_u = [sp.diff(H, ui) for ui in model.inputs]
        sols = sp.solve(grad_u, list(model.inputs), dict=True)
        if len(sols) != 1 or set(sols[0]) != set(model.inputs):
            raise ModelError(f"model {model.name!r}: dH/du = 0 has no unique solution for the inputs")
        u_free = sp.Matrix([sols[0][ui] for ui in model.inputs])
    u_star = u_free.copy()
    if constrained:  # every effort input saturated at its own bound gamma_e
        for e, g in zip(model.effort_indices, gamma_symbols(model)):
            u_star[e] = sat_smooth(u_free[e], g, NU)
    return H, u_free, u_star


def _controls(aug: AugmentedSystem, constrained: bool) -> tuple[list[Any], list[Any]]:
    """``u_free`` and ``u*`` of :func:`_symbolic` in symengine (symbols by name), without its sympy Jacobian
    (a second of a crane's derivation): for a model affine in ``u``, ``u_free = -R^-1 F_u^T lam``."""
    model = aug.model
    lam = [se.Symbol(f"lam_{i}") for i in range(aug.N)]
    us = [se.Symbol(s.name) for s in model.inputs]
    F = [se.sympify(e) for e in aug.F]
    G = [[e.diff(u) for u in us] for e in F]
    if any(g.free_symbols & set(us) for row in G for g in row):  # not affine in u: sympy's solve
        _, u_free_sp, u_star_sp = _symbolic(aug, constrained)
        return [se.sympify(e) for e in u_free_sp], [se.sympify(e) for e in u_star_sp]
    r = model.weights
    u_free = []
    for j in range(len(us)):
        e = -sum((G[i][j] * lam[i] for i in range(len(F)) if G[i][j] != 0), se.Integer(0))
        u_free.append(e if r[j] == 1.0 else e / se.RealDouble(r[j]))
    u_star = list(u_free)
    if constrained:  # every effort input saturated at its own bound gamma_e
        for e, g in zip(model.effort_indices, gamma_symbols(model)):
            u_star[e] = sat_smooth(u_free[e], se.Symbol(g.name), se.Symbol(NU.name))
    return u_free, u_star


@dataclass(frozen=True)
class _Shared:
    """What the unconstrained and the constrained system of one augmented model have in common: the canonical
    right-hand side (in ``y`` and the inputs ``u``), its partial Jacobians and the compiled dynamics, the
    expressions in symengine (symbols by name)."""

    y: list[sp.Symbol]
    ydot: se.DenseMatrix
    f_y: se.DenseMatrix
    f_u: se.DenseMatrix
    u_free: list[Any]
    functions: dict[str, ArrayFun]
    """``control_free``, ``F``, ``F_z``, ``F_u``, compiled."""


_shared_cache: dict[tuple[int, tuple[str, ...]], tuple[Model, _Shared]] = {}


def _shared(aug: AugmentedSystem) -> _Shared:
    """The parts both systems share, derived once per (model, terms): the effort-limited plan after an
    unlimited one (or the other way round) does no Hessian or dynamics again."""
    key = (id(aug.model), tuple(aug.robust))
    hit = _shared_cache.get(key)
    if hit is not None and hit[0] is aug.model:
        return hit[1]
    model, N = aug.model, aug.N
    z = sp.Matrix(aug.z)
    lam = sp.Matrix([sp.Symbol(f"lam_{i}", real=True) for i in range(N)])
    u = sp.Matrix(model.inputs)
    u_free, _ = _controls(aug, False)
    # H = |u|^2/2 + lam^T F: dH/dz = F_z^T lam, so lam' = -F_z^T lam (in y and the inputs u)
    # f_y by blocks: [[F_z, 0], [-H_zz, -F_z^T]], with the Hessian H_zz symmetric; f_u = [F_u; -H_zu]
    F_z, F_u, H_zz, H_zu = _derivatives(aug.F, z, u, lam)
    F = se.DenseMatrix([[se.sympify(e)] for e in aug.F])
    H_z = F_z.T * se.DenseMatrix([[se.Symbol(s.name)] for s in lam])
    y = list(aug.z) + list(lam)
    groups_y, groups_f = (y, model.params, (*gamma_symbols(model), NU)), (aug.z, model.inputs, model.params)
    shared = _Shared(
        y=y, ydot=F.col_join(-H_z),
        f_y=F_z.row_join(se.zeros(N, N)).col_join((-H_zz).row_join(-F_z.T)),
        f_u=F_u.col_join(-H_zu), u_free=u_free,
        functions={"control_free": vectorize(groups_y, se.DenseMatrix([[e] for e in u_free]), "control_free"), "F": vectorize(groups_f, F, "F"),
                   "F_z": vectorize(groups_f, F_z, "F_z", matrix=True),
                   "F_u": vectorize(groups_f, F_u, "F_u", matrix=True)})
    _shared_cache[key] = (model, shared)
    return shared


def _derivatives(F: sp.Matrix, z: sp.Matrix, u: sp.Matrix, lam: sp.Matrix
                 ) -> tuple[se.DenseMatrix, se.DenseMatrix, se.DenseMatrix, se.DenseMatrix]:
    """``F_z``, ``F_u`` and the Hessians ``H_zz = d^2 (lam^T F) / dz^2``, ``H_zu``, differentiated in symengine
    (the same derivatives as sympy's, in C++: 0.03 s against 3 s for the double-pendulum crane robust to a rope
    length), and kept there (symbols by name; bringing them back to sympy took seconds of a crane's derivation)."""
    f = [se.sympify(e) for e in F]
    zs, us, ls = ([se.Symbol(s.name) for s in v] for v in (z, u, lam))
    f_z = [[e.diff(s) for s in zs] for e in f]
    f_u = [[e.diff(s) for s in us] for e in f]
    h_z = [sum((ls[k] * f_z[k][i] for k in range(len(f)) if f_z[k][i] != 0), se.Integer(0)) for i in range(len(zs))]
    h_zz = [[h.diff(s) for s in zs] for h in h_z]
    h_zu = [[h.diff(s) for s in us] for h in h_z]
    return se.DenseMatrix(f_z), se.DenseMatrix(f_u), se.DenseMatrix(h_zz), se.DenseMatrix(h_zu)


def generate(aug: AugmentedSystem, constrained: bool) -> PMPSystem:
    """Derive the canonical system symbolically and compile it (the slow path; the parts that do not depend on
    the limit are derived once for both, :func:`_shared`)."""
    model = aug.model
    shared = _shared(aug)
    u_se = _controls(aug, constrained)[1] if constrained else shared.u_free
    # u = u*(y) is computed first in the generated code; the Jacobian by the chain rule,
    # d/dy f(y, u*(y)) = f_y + f_u du*/dy (differentiating f with u* substituted would repeat u*'s
    # derivative in every entry: minutes of sympy for a 4-state model with two parameters).
    ys = [se.Symbol(s.name) for s in shared.y]
    J = shared.f_y + shared.f_u * se.DenseMatrix([[e.diff(s) for s in ys] for e in u_se])
    defs = list(zip(model.inputs, u_se))
    groups_y = (shared.y, model.params, (*gamma_symbols(model), NU))
    return PMPSystem(
        aug=aug,
        constrained=constrained,
        rhs=vectorize(groups_y, shared.ydot, "rhs", defs=defs),
        jac=vectorize(groups_y, J, "jac", matrix=True, defs=defs),
        control=vectorize(groups_y, se.DenseMatrix([[e] for e in u_se]), "control"),
        **shared.functions,
    )
