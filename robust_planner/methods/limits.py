"""Joint limits in ros2_control's ``joint_limits`` format, as constraints on the plan's states.

A ros2_control user writes the limits of each joint once, in ``joint_limits.yaml`` (MoveIt reads the
same fields under ``robot_description_planning.joint_limits``)::

    joint_limits:
      motor:
        has_velocity_limits: true
        max_velocity: 0.5          # rad/s
        has_effort_limits: true
        max_effort: 2.5            # N m
      deflection:                  # a state expression the model declares (Model.limit_expressions)
        has_position_limits: true
        min_position: -0.12
        max_position: 0.12

The fields and their semantics are ros2_control's: a limit applies only when its ``has_*`` flag is
true, and then its value must be given; ``max_velocity``, ``max_acceleration``, ``max_jerk`` and
``max_effort`` are magnitudes (> 0), ``min_position < max_position``. Each limit becomes a path
constraint ``lo <= c(x, u, du/dt, p) <= hi`` with, for a joint or expression of position ``e(x)``,

.. math::
    c_{pos} = e,\\quad c_{vel} = D e,\\quad c_{acc} = D^2 e,\\quad c_{jerk} = D^3 e,\\qquad
    D g = \\frac{\\partial g}{\\partial x} f(x, u, p) + \\frac{\\partial g}{\\partial u} \\dot u

(derived symbolically from the model: an acceleration depends on the input, a jerk on its rate ``du/dt``,
which is the slope of a piecewise-linear input). ``max_effort`` of an actuated joint bounds the model's
effort input, each input its own (the bounds ``gamma_e`` of every method,
:mod:`robust_planner.methods.effort`). ``has_deceleration_limits`` and
``angle_wraparound`` are refused: no method here honours them. The soft-limit fields (``k_position``,
``k_velocity``, ``soft_lower_limit``, ``soft_upper_limit``) are read and left to the controller.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import sympy as sp
import yaml

from ..util.text import short as _short, yaml_fault, yaml_number
from ..errors import ConfigError
from ..util.inputs import read_text
from ..models.base import Model
from .effort import EffortLimit, bounds, collapse

__all__ = ["Limit", "JointLimits", "KINDS", "FIELDS", "parse_joint_limits", "read_joint_limits_file",
           "limit_overrides", "rate_symbols", "LimitUse", "limit_use", "NO_LIMITS"]

KINDS = ("position", "velocity", "acceleration", "jerk")
"""Limited quantities, by time derivative of the joint's (or expression's) position."""

FIELDS: dict[str, type] = {
    "has_position_limits": bool, "min_position": float, "max_position": float,
    "has_velocity_limits": bool, "max_velocity": float,
    "has_acceleration_limits": bool, "max_acceleration": float,
    "has_deceleration_limits": bool, "max_deceleration": float,
    "has_jerk_limits": bool, "max_jerk": float,
    "has_effort_limits": bool, "max_effort": float,
    "angle_wraparound": bool,
    "has_soft_limits": bool, "k_position": float, "k_velocity": float, "soft_lower_limit": float,
    "soft_upper_limit": float,
}
"""ros2_control's joint-limit fields (``joint_limits/joint_limits.hpp``, ``joint_limits_rosparam.hpp``)."""

_MAGNITUDES = {"velocity": "max_velocity", "acceleration": "max_acceleration", "jerk": "max_jerk"}
_REFUSED = {"has_deceleration_limits": "max_acceleration bounds deceleration too; no method here honours a "
                                       "separate deceleration limit",
            "angle_wraparound": "a plan moves between given positions; wraparound is the controller's"}


@dataclass(frozen=True)
class Limit:
    """One path constraint ``lo <= expr <= hi``.

    Attributes
    ----------
    name : str
        The joint (as the config names it) or the model's expression, e.g. ``"motor"``, ``"deflection"``.
    kind : {"position", "velocity", "acceleration", "jerk"}
    lo, hi : float
        Bounds, in ``unit``.
    unit : str
    expr : sympy.Expr
        In the model's states, inputs, parameters and :func:`rate_symbols`.
    base : sympy.Expr or None
        The position-level quantity whose rate a velocity limit bounds (in states and parameters), None
        otherwise: a move changing it by ``d`` needs at least ``|d| / hi`` s (:meth:`shortest_move`).
    """

    name: str
    kind: str
    lo: float
    hi: float
    unit: str
    expr: sp.Expr
    base: sp.Expr | None = None

    @property
    def label(self) -> str:
        return f"{self.name} {self.kind}"

    @property
    def field(self) -> str:
        """The ros2_control field of this limit (``max_velocity``, ``min_position/max_position``)."""
        return _MAGNITUDES.get(self.kind, "min_position/max_position")

    def describe(self) -> str:
        if self.kind == "position":
            return f"{self.label} in [{self.lo:g}, {self.hi:g}] {self.unit}"
        return f"|{self.label}| <= {self.hi:g} {self.unit}"

    def shortest_move(self, model: Model, x0: np.ndarray, xf: np.ndarray, params: Mapping[str, float]) -> float:
        """(s) A lower bound of the duration of a move from ``x0`` to ``xf``: the change of :attr:`base` at the
        largest speed the limit allows (0 for other limits); no move of this duration or shorter meets it."""
        if self.kind != "velocity" or self.base is None:
            return 0.0
        fn = sp.lambdify((model.states, model.params), self.base, "numpy")
        p = [params[nm] for nm in model.param_names]
        return float(abs(fn(xf, p) - fn(x0, p)) / self.hi)

    def use(self, values: np.ndarray) -> float:
        """Peak use of the limit by ``values``: the largest ``v / hi`` (``hi > 0``) or ``v / lo`` (``lo < 0``)."""
        v = np.asarray(values, dtype=float)
        parts = [v / self.hi] if self.hi > 0 else []
        if self.lo < 0:
            parts.append(v / self.lo)
        if not parts:  # a range that excludes 0: distance beyond either end, as a fraction of the range
            width = self.hi - self.lo
            parts = [1 + (v - self.hi) / width, 1 + (self.lo - v) / width]
        return float(np.max(np.maximum.reduce(parts))) if v.size else 0.0


@dataclass(frozen=True)
class JointLimits:
    """The limits of one request.

    Attributes
    ----------
    limits : tuple of Limit
        The state (path) limits.
    efforts : tuple of (str, float)
        ``max_effort`` by actuated joint (its config name), as given.
    input_bounds : tuple of float
        The bound those give each effort input (:attr:`Model.effort_inputs` order; the tightest joint an
        input drives, inf for an input no joint bounds); empty without any ``max_effort``.
    input_names : tuple of str
        The effort inputs' names (for messages).
    """

    limits: tuple[Limit, ...] = ()
    efforts: tuple[tuple[str, float], ...] = ()
    input_bounds: tuple[float, ...] = ()
    input_names: tuple[str, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.limits) or bool(self.efforts)

    @property
    def max_effort(self) -> float | None:
        """The tightest ``max_effort`` (None when none is given)."""
        return min(v for _, v in self.efforts) if self.efforts else None

    def effort_limit(self, other: EffortLimit) -> EffortLimit:
        """Each effort input's tighter bound of its joints' ``max_effort`` and ``other`` (a request-wide limit:
        one number, or one per input), as an effort limit (:mod:`robust_planner.methods.effort`); None: neither.

        Raises :class:`ConfigError` when some inputs are bounded by a joint and the others by nothing.
        """
        if not self.efforts:
            return other
        b = np.asarray(self.input_bounds, dtype=float)
        if other is not None:
            b = np.minimum(b, np.asarray(other, dtype=float))
        if not np.all(np.isfinite(b)):
            loose = ", ".join(nm for nm, v in zip(self.input_names, b) if not math.isfinite(v))
            given = ", ".join(nm for nm, _ in self.efforts)
            raise ConfigError(f"joint_limits: max_effort bounds {given} but no limit bounds the effort input(s) "
                              f"{loose}: give every actuated joint a max_effort, or an effort limit for the others")
        return collapse(b)

    def without(self, label: str) -> "JointLimits":
        return replace(self, limits=tuple(lim for lim in self.limits if lim.label != label))

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Back to the ros2_control mapping (joint -> fields)."""
        out: dict[str, dict[str, Any]] = {}
        for lim in self.limits:
            entry = out.setdefault(lim.name, {})
            if lim.kind == "position":
                entry.update(has_position_limits=True, min_position=lim.lo, max_position=lim.hi)
            else:
                entry.update({f"has_{lim.kind}_limits": True, _MAGNITUDES[lim.kind]: lim.hi})
        for name, value in self.efforts:
            out.setdefault(name, {}).update(has_effort_limits=True, max_effort=value)
        return out


NO_LIMITS = JointLimits()


def rate_symbols(model: Model) -> tuple[sp.Symbol, ...]:
    """The inputs' time derivatives ``du/dt``, one symbol per input (``rate_<input>``)."""
    return tuple(sp.Symbol(f"rate_{u}", real=True) for u in model.input_names)


def _derivative(model: Model, expr: sp.Expr) -> sp.Expr:
    """``D expr = d expr/dx f + d expr/du du/dt`` (see the module doc)."""
    x, u = sp.Matrix(model.states), sp.Matrix(model.inputs)
    rates = sp.Matrix(rate_symbols(model))
    e = sp.Matrix([expr])
    return sp.expand((e.jacobian(x) * model.f + e.jacobian(u) * rates)[0])


def _position(model: Model, joint_names: Sequence[str], name: str, where: str) -> tuple[sp.Expr, str]:
    """The position expression of a joint (by its config name) or a declared expression, and its unit."""
    if name in joint_names:
        j = model.joints[list(joint_names).index(name)]
        i = model.state_index(j.position)
        return model.states[i], model.state_units[i]
    if name in model.limit_expressions:
        expr = model.limit_expressions[name]
        units = {model.state_units[model.state_names.index(str(s))] for s in expr.free_symbols
                 if str(s) in model.state_names}
        return expr, units.pop() if len(units) == 1 else ""
    known = ", ".join(joint_names) + (f"; expressions: {', '.join(model.limit_expressions)}"
                                      if model.limit_expressions else "")
    raise ConfigError(f"{where}: unknown joint {name!r} (joints of model {model.name!r}: {known})")


_RATE_UNITS = {"velocity": "/s", "acceleration": "/s^2", "jerk": "/s^3"}


def _number(fields: Mapping[str, Any], key: str, where: str) -> float:
    value = fields.get(key)
    if value is None:
        flag = "has_position_limits" if "position" in key else f"has_{key.split('_', 1)[1]}_limits"
        raise ConfigError(f"{where}.{key}: {flag} is true, so {key} must be given")
    number = yaml_number(value)  # ``1e-3`` is a double for rcl, a string for YAML 1.1
    if number is None or not math.isfinite(number):
        raise ConfigError(f"{where}.{key}: expected a finite number, got {_short(value)}")
    return number


def _check_fields(fields: Any, where: str) -> dict[str, Any]:
    if not isinstance(fields, dict):
        raise ConfigError(f"{where}: expected a mapping of ros2_control joint-limit fields, got {_short(fields)}")
    for key, value in fields.items():
        if key not in FIELDS:
            raise ConfigError(f"{where}: unknown joint-limit field {key!r} (ros2_control's fields: "
                              f"{', '.join(FIELDS)})")
        if FIELDS[key] is bool and not isinstance(value, bool):
            raise ConfigError(f"{where}.{key}: expected true or false, got {_short(value)}")
        if key in _REFUSED and value:
            raise ConfigError(f"{where}.{key}: refused: {_REFUSED[key]}")
    return dict(fields)


def _joint_limits(model: Model, joint_names: Sequence[str], name: str, fields: dict[str, Any],
                  where: str) -> list[Limit]:
    """The path limits one joint's fields declare (``max_effort`` is read by :func:`parse_joint_limits`)."""
    expr, unit = _position(model, joint_names, name, where)
    base = expr
    out: list[Limit] = []
    for kind in KINDS:
        if kind != "position":
            expr = _derivative(model, expr)
        if not fields.get(f"has_{kind}_limits", False):
            continue
        if kind == "position":
            lo, hi = _number(fields, "min_position", where), _number(fields, "max_position", where)
            if not lo < hi:
                raise ConfigError(f"{where}: min_position must be below max_position, got [{lo:g}, {hi:g}]")
        else:
            hi = _number(fields, _MAGNITUDES[kind], where)
            if hi <= 0:
                raise ConfigError(f"{where}.{_MAGNITUDES[kind]}: must be > 0 (a magnitude), got {hi:g}")
            lo = -hi
        out.append(Limit(name, kind, lo, hi, unit + _RATE_UNITS.get(kind, ""), expr,
                         base if kind == "velocity" else None))
    return out


def _effort(model: Model, joint_names: Sequence[str], name: str, fields: dict[str, Any], where: str) -> float | None:
    if not fields.get("has_effort_limits", False):
        return None
    value = _number(fields, "max_effort", where)
    if value <= 0:
        raise ConfigError(f"{where}.max_effort: must be > 0 (a magnitude), got {value:g}")
    actuated = [jn for jn, j in zip(joint_names, model.joints) if j.actuated]
    if name not in actuated:
        raise ConfigError(f"{where}.max_effort: {name!r} is not an actuated joint of model {model.name!r} "
                          f"(actuated: {', '.join(actuated)}); an effort limit bounds its input "
                          f"{model.effort_label}")
    return value


def parse_joint_limits(model: Model, joint_names: Sequence[str], mapping: Any,
                       where: str = "joint_limits") -> JointLimits:
    """Validate a ros2_control ``joint_limits`` mapping (joint or expression name -> fields).

    Raises :class:`ConfigError` naming the joint and the field: an unknown joint, an unknown field, a flag
    without its value, a negative magnitude, ``min_position >= max_position``, a refused field.
    """
    if mapping is None or mapping == {}:
        return NO_LIMITS
    if not isinstance(mapping, dict):
        raise ConfigError(f"{where}: expected a mapping of joint names to limits, got {_short(mapping)}")
    limits: list[Limit] = []
    efforts: list[tuple[str, float]] = []
    bound = np.full(len(model.effort_inputs), math.inf)
    for name, raw in mapping.items():
        at = f"{where}.{name}"
        fields = _check_fields(raw, at)
        limits.extend(_joint_limits(model, joint_names, str(name), fields, at))
        value = _effort(model, joint_names, str(name), fields, at)
        if value is not None:  # the joint's input: one input driving several joints takes the tightest
            efforts.append((str(name), value))
            e = model.effort_indices.index(model.effort_of(model.joints[list(joint_names).index(str(name))]))
            bound[e] = min(bound[e], value)
    if not efforts:
        return JointLimits(tuple(limits))
    return JointLimits(tuple(limits), tuple(efforts), tuple(float(b) for b in bound), model.effort_inputs)


def _unflatten(params: Mapping[str, Any]) -> dict[str, Any]:
    """``joint_limits.motor.max_velocity: 0.5`` (a flattened ROS parameter) back to nested mappings."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        parts = key.split(".")
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


def read_joint_limits_file(path: str | Path) -> dict[str, Any]:
    """The ``joint_limits`` mapping of a ros2_control ``joint_limits.yaml`` (not yet checked on a model).

    Accepted layouts: a top-level ``joint_limits:``; MoveIt's ``robot_description_planning: joint_limits:``;
    or either inside a node's ``ros__parameters`` (flattened ``joint_limits.J.F`` keys included).
    """
    path = Path(path)
    text = read_text(path, "joint limits file", ConfigError)
    try:
        doc = yaml.safe_load(text)
    except (yaml.YAMLError, ValueError) as exc:
        raise ConfigError(f"{path}: {yaml_fault(exc)}") from None
    found = _find_limits(doc)
    if found is None:
        raise ConfigError(f"{path}: no joint_limits mapping (expected joint_limits: {{JOINT: {{has_velocity_limits: "
                          "true, max_velocity: ...}}}}, as ros2_control's joint_limits.yaml)")
    return found


def _find_limits(doc: Any) -> dict[str, Any] | None:
    if not isinstance(doc, dict):
        return None
    if isinstance(doc.get("joint_limits"), dict):
        return dict(doc["joint_limits"])
    flat = {k: v for k, v in doc.items() if isinstance(k, str) and k.startswith("joint_limits.")}
    if flat:
        return dict(_unflatten(flat)["joint_limits"])
    for key in ("robot_description_planning", "ros__parameters"):
        hit = _find_limits(doc.get(key))
        if hit is not None:
            return hit
    sections = [v for v in doc.values() if isinstance(v, dict) and "ros__parameters" in v]
    for section in sections:
        hit = _find_limits(section)
        if hit is not None:
            return hit
    return None


_OVERRIDE_FIELDS = {"max_velocity": "velocity", "max_acceleration": "acceleration", "max_jerk": "jerk",
                    "max_effort": "effort"}


def limit_overrides(base: Mapping[str, Any], field_name: str, texts: Sequence[str], option: str) -> dict[str, Any]:
    """``base`` (a ``joint_limits`` mapping) with ``NAME=VALUE`` overrides of one field applied.

    ``field_name`` is ``max_velocity``, ``max_acceleration``, ``max_jerk``, ``max_effort`` or ``position``
    (``NAME=LO:HI``); each override sets the field's ``has_*`` flag. Values are checked later, on the model.
    """
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for text in texts:
        for item in (s for s in text.split(",") if s.strip()):
            name, sep, value = item.partition("=")
            if not sep or not name.strip():
                raise ConfigError(f"{option}: expected NAME=VALUE, got {item!r}")
            entry = out.setdefault(name.strip(), {})
            if not isinstance(entry, dict):
                raise ConfigError(f"{option}: joint_limits.{name.strip()} is not a mapping")
            if field_name == "position":
                lo, sep2, hi = value.partition(":")
                if not sep2:
                    raise ConfigError(f"{option}: expected NAME=LO:HI, got {item!r}")
                entry.update(has_position_limits=True, min_position=_float(lo, option),
                             max_position=_float(hi, option))
            else:
                magnitude = _float(value, option)
                if magnitude <= 0:
                    raise ConfigError(f"{option} {item.strip()}: {field_name} must be > 0 (a magnitude), "
                                      f"got {magnitude:g}")
                entry.update({f"has_{_OVERRIDE_FIELDS[field_name]}_limits": True, field_name: magnitude})
    return out


def _float(text: str, option: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{option}: expected a number, got {text.strip()!r}") from None
    if not math.isfinite(value):
        raise ConfigError(f"{option}: expected a finite number, got {text.strip()!r}")
    return value


# --- evaluation -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LimitUse:
    """Peak use of one limit by a plan: ``peak`` (the extreme value) and ``use`` (fraction of the limit)."""

    label: str
    bound: str
    peak: float
    use: float

    def to_dict(self) -> dict[str, Any]:
        return {"limit": self.label, "bound": self.bound, "peak": self.peak, "use": self.use}


_evaluators: dict[tuple[int, str, str], tuple[Model, Callable[..., Any]]] = {}


def evaluator(model: Model, lim: Limit) -> Callable[..., Any]:
    """``c(x, u, du, p)`` of a limit, vectorised: x (n, K), u and du (n_u, K), p (n_p,)."""
    key = (id(model), lim.label, sp.srepr(lim.expr))
    hit = _evaluators.get(key)
    if hit is None or hit[0] is not model:
        fn = sp.lambdify((model.states, model.inputs, rate_symbols(model), model.params), lim.expr, "numpy")
        hit = (model, fn)
        _evaluators[key] = hit
    return hit[1]


def values(model: Model, lim: Limit, x: np.ndarray, u: np.ndarray, du: np.ndarray,
           p: np.ndarray) -> np.ndarray:
    """The limited quantity at K points: x (K, n), u and du (K, n_u); shape (K,)."""
    out = evaluator(model, lim)(x.T, u.T, du.T, p)
    return np.broadcast_to(np.asarray(out, dtype=float), (x.shape[0],)).copy()


def limit_use(model: Model, limits: JointLimits, x: np.ndarray, u: np.ndarray, du: np.ndarray,
              p: np.ndarray, effort_limit: EffortLimit = None) -> tuple[LimitUse, ...]:
    """Peak use of every limit (and of the effort limit) on the samples ``x`` (K, n), ``u``, ``du`` (K, n_u)."""
    out = []
    for lim in limits.limits:
        v = values(model, lim, x, u, du, p)
        i = int(np.argmax(np.abs(v))) if v.size else 0
        out.append(LimitUse(lim.label, lim.describe(), float(v[i]) if v.size else 0.0, lim.use(v)))
    if effort_limit is not None:
        for name, idx, b in zip(model.effort_inputs, model.effort_indices, map(float, bounds(model, effort_limit))):
            if not math.isfinite(b):  # an input no limit bounds
                continue
            e = u[:, idx]
            peak = float(np.abs(e).max()) if e.size else 0.0
            out.append(LimitUse(f"{name} effort", f"|{name}| <= {b:g}", peak, peak / b))
    return tuple(out)
