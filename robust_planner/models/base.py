"""Symbolic plant model: the single definition every other module derives from.

A model is written once, in sympy, as a first-order system

.. math::  \\dot x = f(x, u, p), \\qquad x \\in \\mathbb R^n,\\ u \\in \\mathbb R^{n_u},\\ p \\in \\mathbb R^{n_p}

together with the metadata the planner, the evaluation and the ROS layer need:
state names and units, which states are joint positions and velocities, which
input is the actuator effort, and the energy function used to measure
residual vibration.

The dynamics must be affine in the inputs (``f = a(x, p) + G(x, p) u``), which
holds for every mechanical system driven by forces, torques or accelerations.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Mapping, Sequence

import sympy as sp

from ..errors import ModelError
from ..util.text import short as _short

__all__ = ["Joint", "Model", "Q_REF", "A_REF"]

#: Magnitudes a parameter value may have (a cap: beyond it the dynamics overflow or become singular).
PARAMETER_CAP = (1e-9, 1e9)

#: Symbols of :attr:`Model.rigid_effort`: position and acceleration of a rigid move.
Q_REF, A_REF = sp.symbols("q_ref a_ref", real=True)


@dataclass(frozen=True)
class Joint:
    """A joint of the plant: the states holding its position and velocity.

    Attributes
    ----------
    name : str
        Default joint name (configs may rename joints).
    position : str
        Name of the state holding the joint position (rad or m).
    velocity : str
        Name of the state holding the joint velocity (rad/s or m/s).
    actuated : bool
        True for the joint the actuator drives directly (the motor side).
    """

    name: str
    position: str
    velocity: str
    actuated: bool = False


#: Names the generated code uses itself (its module and helpers), and Python's keywords.
RESERVED_NAMES = frozenset({"numpy", "np", "math", "sympy", "sp"})


def _unusable_name(name: str) -> str:
    """Why ``name`` cannot be a state, input or parameter name ("" when it can)."""
    import keyword

    if not name.isidentifier():
        return "not a Python identifier: letters, digits and _, not starting with a digit"
    if keyword.iskeyword(name) or keyword.issoftkeyword(name):
        return "a Python keyword"
    if name.startswith("_"):
        return "names starting with _ are the generated code's own"
    if name in RESERVED_NAMES:
        return "the generated code uses that name"
    return ""


@dataclass(frozen=True)
class Model:
    """A plant model ``dx/dt = f(x, u, p)`` defined symbolically.

    Attributes
    ----------
    name : str
        Registry name, e.g. ``"flexible_joint"``.
    states : tuple of sympy.Symbol, length n
    state_units : tuple of str, length n
    inputs : tuple of sympy.Symbol, length n_u
    input_units : tuple of str, length n_u
    params : tuple of sympy.Symbol, length n_p
    nominal : tuple of float, length n_p
        Nominal parameter values, in the units of ``param_units``.
    param_units : tuple of str, length n_p
    f : sympy.Matrix, shape (n, 1)
        Right-hand side of the dynamics.
    joints : tuple of Joint
    effort_input : str or tuple of str
        Name of the input that is the actuator effort (the one an effort
        limit ``|u| <= gamma`` applies to); with several actuated joints,
        one effort input per actuated joint, in the order of
        :attr:`actuated_joints` (the ``k``-th drives the ``k``-th). The
        limit ``gamma`` bounds each of them: ``|u_e| <= gamma``.
    input_weights : tuple of float, length n_u, or ()
        Weights ``r_i > 0`` of the cost ``J = 1/2 int sum_i r_i u_i^2 dt``
        (``()``: every weight 1, the paper's ``1/2 int u^T u dt``).
    energy : sympy.Expr
        Energy of the plant in ``x``, ``p`` and, optionally, the effort input
        (held constant after the move: this makes the energy conserved for a
        holding force). The residual energy of a move is
        ``energy(x(tf)) - energy(x_goal)``.
    description : str
    rigid_effort : sympy.Expr, tuple of sympy.Expr, or None
        (A tuple: one per effort input, each in its own actuated joint's reference.) Effort that moves the plant as a rigid body along a reference with
        actuated-joint position ``Q_REF`` and acceleration ``A_REF`` (its
        flexibility ignored), in the parameters: the smooth command an input
        shaper is convolved with, e.g. ``(J1 + J2) a_ref``. None: the
        nominal minimum-effort plan serves as the shaper's base command.
    position_variant : str
        Name of the model of the same plant behind a position drive (the
        actuated joints' accelerations as inputs), if there is one; ``compare``
        plans with it for position-mode execution.
    limit_expressions : mapping of str to sympy.Expr
        Position-level state expressions a joint limit may bound under a name of its own, as a joint
        (:mod:`robust_planner.methods.limits`): e.g. ``{"deflection": q2 - q1}``, a rope angle. In states and
        parameters only.
    """

    name: str
    states: tuple[sp.Symbol, ...]
    state_units: tuple[str, ...]
    inputs: tuple[sp.Symbol, ...]
    input_units: tuple[str, ...]
    params: tuple[sp.Symbol, ...]
    nominal: tuple[float, ...]
    param_units: tuple[str, ...]
    f: sp.Matrix
    joints: tuple[Joint, ...]
    effort_input: str | tuple[str, ...]
    energy: sp.Expr
    description: str = ""
    rigid_effort: sp.Expr | tuple[sp.Expr, ...] | None = None
    position_variant: str = ""
    limit_expressions: Mapping[str, sp.Expr] = field(default_factory=dict, compare=False)
    input_weights: tuple[float, ...] = ()
    source: Any = field(default=None, compare=False, repr=False)
    """:class:`~robust_planner.models.ModelSource`, set by the registry when the model is loaded."""
    _index: Mapping[str, int] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        n, nu, npar = len(self.states), len(self.inputs), len(self.params)
        if self.f.shape != (n, 1):
            raise ModelError(
                f"model {self.name!r}: f must have shape ({n}, 1), got {self.f.shape}"
            )
        for label, seq, size in (
            ("state_units", self.state_units, n),
            ("input_units", self.input_units, nu),
            ("nominal", self.nominal, npar),
            ("param_units", self.param_units, npar),
        ):
            if len(seq) != size:
                raise ModelError(
                    f"model {self.name!r}: {label} must have {size} entries, got {len(seq)}"
                )
        names = self.state_names + self.input_names + self.param_names
        for kind, group in (("state", self.state_names), ("input", self.input_names), ("parameter", self.param_names)):
            for nm in group:
                why = _unusable_name(nm)
                if why:
                    raise ModelError(f"model {self.name!r}: {kind} name {nm!r} cannot be used ({why}); "
                                     "rename that sympy symbol")
        for pname, value in zip(self.param_names, self.nominal):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ModelError(f"model {self.name!r}: the nominal value of {pname} must be a finite number, "
                                 f"got {str(value)[:40]!r}")
        if len(set(names)) != len(names):
            raise ModelError(f"model {self.name!r}: state, input and parameter names must be unique")
        allowed = set(self.states) | set(self.inputs) | set(self.params)
        extra = self.f.free_symbols - allowed
        if extra:
            raise ModelError(f"model {self.name!r}: f uses undeclared symbols {sorted(map(str, extra))}")
        extra = self.energy.free_symbols - allowed
        if extra:
            raise ModelError(
                f"model {self.name!r}: energy uses undeclared symbols {sorted(map(str, extra))}"
            )
        for rigid in self.rigid_efforts or ():
            extra = sp.sympify(rigid).free_symbols - set(self.params) - {Q_REF, A_REF}
            if extra:
                raise ModelError(f"model {self.name!r}: rigid_effort may use parameters, q_ref and a_ref only, "
                                 f"not {sorted(map(str, extra))}")
        self._check_inputs()
        for j in self.joints:
            for s in (j.position, j.velocity):
                if s not in self.state_names:
                    raise ModelError(f"model {self.name!r}: joint {j.name!r} names unknown state {s!r}")
        if not any(j.actuated for j in self.joints):
            raise ModelError(f"model {self.name!r}: at least one joint must be actuated")
        self._check_limit_expressions()
        u = sp.Matrix(self.inputs)
        second = (sp.diff(e, ui) for e in self.f.jacobian(u) for ui in self.inputs)
        if any(e != 0 and sp.simplify(e) != 0 for e in second):
            raise ModelError(f"model {self.name!r}: the dynamics must be affine in the inputs")

    def _check_inputs(self) -> None:
        efforts = self.effort_inputs
        if not efforts or len(set(efforts)) != len(efforts):
            raise ModelError(f"model {self.name!r}: effort_input must name one input or several distinct ones, "
                             f"got {self.effort_input!r}")
        for name in efforts:
            if name not in self.input_names:
                raise ModelError(f"model {self.name!r}: effort_input {name!r} is not an input "
                                 f"(inputs: {', '.join(self.input_names)})")
        n_act = sum(j.actuated for j in self.joints)
        if len(efforts) > 1 and len(efforts) != n_act:
            raise ModelError(f"model {self.name!r}: {len(efforts)} effort inputs need as many actuated joints "
                             f"(one each, in order), got {n_act}")
        rigid = self.rigid_efforts
        if rigid is not None and len(rigid) != len(efforts):
            raise ModelError(f"model {self.name!r}: rigid_effort must have one expression per effort input "
                             f"({len(efforts)}), got {len(rigid)}")
        w = self.input_weights
        if w and (len(w) != len(self.inputs) or not all(
                isinstance(r, (int, float)) and not isinstance(r, bool) and math.isfinite(r) and r > 0 for r in w)):
            raise ModelError(f"model {self.name!r}: input_weights must be {len(self.inputs)} finite numbers > 0 "
                             f"(one per input), got {_short(w)}")

    def _check_limit_expressions(self) -> None:
        taken = set(self.state_names) | {j.name for j in self.joints}
        for nm, expr in dict(self.limit_expressions).items():
            if not (isinstance(nm, str) and nm.isidentifier()) or nm in taken:
                raise ModelError(f"model {self.name!r}: limit expression name {nm!r} must be an identifier that "
                                 "is not a state or joint name")
            extra = sp.sympify(expr).free_symbols - set(self.states) - set(self.params)
            if extra:
                raise ModelError(f"model {self.name!r}: limit expression {nm!r} may use states and parameters "
                                 f"only, not {sorted(map(str, extra))}")

    # --- name helpers -------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of states."""
        return len(self.states)

    @cached_property
    def state_names(self) -> tuple[str, ...]:
        return tuple(str(s) for s in self.states)

    @cached_property
    def input_names(self) -> tuple[str, ...]:
        return tuple(str(s) for s in self.inputs)

    @cached_property
    def param_names(self) -> tuple[str, ...]:
        return tuple(str(s) for s in self.params)

    @property
    def effort_inputs(self) -> tuple[str, ...]:
        """The effort inputs' names (one per actuated joint when there are several)."""
        e = self.effort_input
        return (e,) if isinstance(e, str) else tuple(e)

    @property
    def effort_indices(self) -> tuple[int, ...]:
        """Indices of the effort inputs in :attr:`inputs`."""
        return tuple(self.input_names.index(e) for e in self.effort_inputs)

    @property
    def effort_index(self) -> int:
        """Index of the (first) effort input: the one of a single-axis model."""
        return self.effort_indices[0]

    @property
    def effort_label(self) -> str:
        """``"u"`` or ``"Fx, Fy"``: the effort inputs in messages."""
        return ", ".join(self.effort_inputs)

    @property
    def weights(self) -> tuple[float, ...]:
        """The cost weights ``r_i`` (shape (n_u,)): :attr:`input_weights`, or every one 1."""
        return tuple(float(r) for r in self.input_weights) or (1.0,) * len(self.inputs)

    @property
    def rigid_efforts(self) -> tuple[sp.Expr, ...] | None:
        """:attr:`rigid_effort` as a tuple (one per effort input), None when the model has none."""
        r = self.rigid_effort
        if r is None:
            return None
        return tuple(r) if isinstance(r, (tuple, list)) else (r,)

    def effort_of(self, joint: Joint) -> int:
        """Index of the input driving the actuated ``joint`` (in :attr:`inputs`)."""
        act = self.actuated_joints
        if len(self.effort_inputs) == 1:
            return self.effort_index
        return self.effort_indices[act.index(joint)]

    def joint_efforts(self, u: Any) -> Any:
        """Each joint's effort, shape (K, n_joints), from inputs ``u`` of shape (K, n_u): an actuated joint's
        is the input driving it (:meth:`effort_of`), the others' 0 (as a JointState carries them)."""
        import numpy as np

        uu = np.atleast_2d(np.asarray(u, dtype=float))
        out = np.zeros((uu.shape[0], len(self.joints)))
        for i, j in enumerate(self.joints):
            if j.actuated:
                out[:, i] = uu[:, self.effort_of(j)]
        return out

    def cost_density(self, u: Any) -> Any:
        """``1/2 sum_i r_i u_i^2`` of inputs ``u`` of shape (K, n_u): shape (K,)."""
        import numpy as np

        return 0.5 * np.asarray(u, dtype=float) ** 2 @ np.asarray(self.weights)

    @property
    def actuated_joints(self) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.actuated)

    def state_index(self, name: str) -> int:
        index = self._index.get(name)
        if index is None:
            index = self.state_names.index(name)
            self._index[name] = index  # type: ignore[index]  # a cache filled on a frozen dataclass
        return index

    def param(self, name: str) -> sp.Symbol:
        """The parameter symbol called ``name``; :class:`ModelError` if unknown."""
        try:
            return self.params[self.param_names.index(name)]
        except ValueError:
            raise ModelError(
                f"model {self.name!r} has no parameter {name!r} "
                f"(parameters: {', '.join(self.param_names)})"
            ) from None

    def domain(self, name: str) -> str:
        """The domain of parameter ``name`` from its sympy assumptions: ``"> 0"``, ``">= 0"``,
        ``"< 0"``, ``"<= 0"`` or ``"real"`` (any finite value)."""
        sym = self.param(name)
        for attr, text in (("is_positive", "> 0"), ("is_negative", "< 0"), ("is_nonnegative", ">= 0"),
                           ("is_nonpositive", "<= 0")):
            if getattr(sym, attr):
                return text
        return "real"

    def check_parameter(self, name: str, value: float, where: str | None = None) -> float:
        """``value`` if it is a finite number in the declared domain of ``name``, else :class:`ModelError`."""
        label = where or name
        dom = self.domain(name)
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ModelError(f"{label} must be a number, got {_short(value)}") from None
        ok = math.isfinite(v) and {"> 0": v > 0, "< 0": v < 0, ">= 0": v >= 0, "<= 0": v <= 0}.get(dom, True)
        if not ok:
            want = "finite" if dom == "real" else f"finite and {dom} (declared so in model {self.name!r})"
            raise ModelError(f"{label} must be {want}, got {v!r}")
        lo = PARAMETER_CAP[0] if dom in ("> 0", "< 0") else 0.0
        if abs(v) > PARAMETER_CAP[1] or (v != 0 and abs(v) < lo):
            raise ModelError(f"{label} must have a magnitude within [{PARAMETER_CAP[0]:g}, {PARAMETER_CAP[1]:g}] "
                             f"(PARAMETER_CAP), got {v!r}")
        return v

    def parameter_values(self, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
        """Nominal parameter values with ``overrides`` applied (checked by name)."""
        values = dict(zip(self.param_names, map(float, self.nominal)))
        for key, val in (overrides or {}).items():
            values[key] = self.check_parameter(key, val, f"parameter {key}")
        return values

    def rest_state(self, positions: Sequence[float]) -> list[float]:
        """State vector at rest with the given joint positions (velocities 0).

        ``positions`` has one entry per joint, or a single entry applied to
        every joint (only when all joint positions share one unit). States that are neither joint position nor velocity are 0.
        """
        pos = list(positions)
        if len(pos) == 1 and len(self.joints) > 1:
            units = {self.state_units[self.state_index(j.position)] for j in self.joints}
            if len(units) > 1:
                raise ModelError(
                    f"one position for the {len(self.joints)} joints of model {self.name!r} is ambiguous (their "
                    f"units differ); give one per joint: " + ", ".join(
                        f"{j.name} [{self.state_units[self.state_index(j.position)]}]" for j in self.joints))
            pos = pos * len(self.joints)
        if len(pos) != len(self.joints):
            raise ModelError(
                f"model {self.name!r} has {len(self.joints)} joints "
                f"({', '.join(j.name for j in self.joints)}), got {len(pos)} positions"
            )
        x = [0.0] * self.n
        for j, q in zip(self.joints, pos):
            x[self.state_index(j.position)] = float(q)
        return x
