"""Planner configuration: the ``ros__parameters`` YAML shared by the CLI and the ROS nodes.

A config file is standard ROS 2 parameter YAML::

    planner_node:            # or /**
      ros__parameters:
        model: flexible_joint
        model_parameters: {J1: 1.0, J2: 1.0, k: 1.0}
        joint_names: [motor, link]
        start_positions: [0.1]     # one per joint, or one for all
        goal_positions: [0.0]
        duration: "2.0"            # seconds, or "auto"
        robust_parameters: ""      # comma-separated, "" = nominal plan
        effort_limit: 0.0          # 0 = no limit
        joint_limits_file: ""      # a ros2_control joint_limits.yaml
        joint_limits:              # ros2_control's fields, by joint (or a model's limit expression)
          motor: {has_velocity_limits: true, max_velocity: 0.5}
        smoothing_nu: 1.0e-9
        sample_period: 0.004
        publish_effort: false
        start_from: measured       # planner node: start at the measured /joint_states, or "parameter"
        joint_states_topic: /joint_states
        max_state_age: 0.5         # s: an older measurement waits as long for a fresh one, then is refused
        start_delay: 0.0           # s: plan for a start this long after the measurement (stamped)
"""
from __future__ import annotations

import array
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import yaml

from ..util.text import short as _short, yaml_number
from ..errors import ConfigError, ModelError
from ..util.inputs import read_text
from ..methods.effort import EffortLimit
from ..methods.limits import NO_LIMITS, JointLimits, parse_joint_limits, read_joint_limits_file
from ..dynamics.metrics import energy_violation
from ..models import get_model
from ..dynamics.rest import rest_from_positions, rest_violation
from ..dynamics.sensitivity import parse_terms
from ..models.base import Model
from .parameters import CONFIG_KEYS, PLANNER_BY_NAME, check
from ..methods.planning import AUTO, PlanOptions, PlanRequest
from ..methods.planning import Status, diagnose, plan

if TYPE_CHECKING:
    from ..methods.planning import Plan, PlanRequest

__all__ = ["PlannerConfig", "load_config", "from_parameters", "parse_duration", "model_ref", "overlay"]


@dataclass(frozen=True)
class PlannerConfig:
    """A validated planning problem.

    Attributes
    ----------
    model : Model
    parameters : dict of str to float
        All model parameters (nominal values with overrides applied).
    joint_names : tuple of str
    start_positions, goal_positions : tuple of float
        One per joint (rad or m).
    duration : float or None
        ``tf`` (s); None means ``auto`` (shortest feasible).
    robust_terms : tuple of str
    effort_limit : float or None
    nu : float
    sample_period : float
        Output sample period (s).
    publish_effort : bool
    start_from : {"measured", "parameter"}
        Planner node: start ``~/plan`` at the latest measured state (positions and velocities), or at
        ``start_positions`` at rest. The command line always plans from ``start_positions``.
    joint_states_topic : str
    max_state_age : float
        (s) Oldest accepted measurement.
    start_delay : float
        (s) The plan starts this long after the measurement's stamp: the measured state is
        predicted forward on the model (holding effort) and the trajectory's ``header.stamp`` says when.
    joint_limits : JointLimits
        The joint limits of ``joint_limits_file`` with the ``joint_limits`` mapping on top
        (:mod:`robust_planner.methods.limits`); ``max_effort`` tightens ``effort_limit``.
    joint_limits_file : str
    limits_mapping : dict
        The merged ros2_control mapping the limits were read from.
    """

    model: Model
    parameters: dict[str, float]
    joint_names: tuple[str, ...]
    start_positions: tuple[float, ...]
    goal_positions: tuple[float, ...]
    duration: float | None
    robust_terms: tuple[str, ...] = ()
    effort_limit: float | None = None
    nu: float = 1e-9
    sample_period: float = 0.004
    publish_effort: bool = False
    start_from: str = "measured"
    joint_states_topic: str = "/joint_states"
    max_state_age: float = 0.5
    start_delay: float = 0.0
    joint_limits: JointLimits = NO_LIMITS
    joint_limits_file: str = ""
    limits_mapping: dict[str, Any] = field(default_factory=dict, compare=False)
    source: str = field(default="<parameters>", compare=False)

    @property
    def limit(self) -> EffortLimit:
        """The effort limit every plan meets: ``effort_limit`` tightened by each joint's ``max_effort`` (one bound
        per effort input when they differ, :mod:`robust_planner.methods.effort`)."""
        return self.joint_limits.effort_limit(self.effort_limit)

    @property
    def robust_parameters(self) -> tuple[str, ...]:
        """Deprecated alias of :attr:`robust_terms` (the terms are not only parameter names: ``k@0.7``)."""
        import warnings

        warnings.warn("robust_parameters is deprecated; use robust_terms", DeprecationWarning, stacklevel=2)
        return self.robust_terms

    @property
    def start_state(self) -> list[float]:
        """The start at rest (shape (n,)): :func:`~robust_planner.dynamics.rest.rest_from_positions`."""
        return rest_from_positions(self.model, self.start_positions, self.parameters)

    @property
    def goal_state(self) -> list[float]:
        """The goal at rest (shape (n,)); with one position per actuated joint, the others where it rests."""
        return rest_from_positions(self.model, self.goal_positions, self.parameters)

    def request(self, start: list[float] | None = None, warm_start: bool = True) -> "PlanRequest":
        """This problem as a :class:`~robust_planner.methods.request.PlanRequest`; ``start`` (shape (n,))
        replaces the rest start state, e.g. a measured state; ``warm_start`` false solves it cold (a result
        that depends on nothing this process planned before: a motion library's entries).

        Raises :class:`ConfigError` when auto is asked without an effort limit.
        """

        if self.duration is None and self.limit is None:
            raise ConfigError("duration 'auto' needs an effort limit > 0 (set effort_limit, or max_effort in "
                              "joint_limits)")
        return PlanRequest(self.model, start if start is not None else self.start_state, self.goal_state,
                           AUTO if self.duration is None else self.duration, self.robust_terms, self.limit,
                           self.parameters, self.joint_limits if self.joint_limits else None,
                           PlanOptions(nu=self.nu, warm_start=warm_start))

    def plan(self, start: list[float] | None = None, warm_start: bool = True) -> "Plan":
        """Solve this problem (:meth:`request`): a fixed duration, or the shortest one when ``duration`` is auto;
        a plan the joint limits make infeasible says which limits bind."""

        request = self.request(start, warm_start)
        x0 = start if start is not None else self.start_state
        res = plan(request)
        if not request.auto and not res.success and res.status is Status.INFEASIBLE:

            res = replace(res, message=diagnose(res))
        why = None if start is not None else rest_violation(self.model, x0, self.parameters)
        if why:
            res = replace(res, warnings=res.warnings + (
                f"the start ({_joint_text(self.model, self.joint_names, self.start_positions)}) "
                f"is not a rest state: {why}; the plan starts from it as given",))
        return res

    def with_(self, **changes: Any) -> "PlannerConfig":
        """A copy with ``changes`` applied and validated again."""
        merged = {**self.as_parameters(), **changes}
        return from_parameters(merged, self.source)

    def as_parameters(self) -> dict[str, Any]:
        return {
            "model": model_ref(self.model),
            "model_parameters": dict(self.parameters),
            "joint_names": list(self.joint_names),
            "start_positions": list(self.start_positions),
            "goal_positions": list(self.goal_positions),
            "duration": "auto" if self.duration is None else self.duration,
            "robust_parameters": ",".join(self.robust_terms),
            "effort_limit": 0.0 if self.effort_limit is None else self.effort_limit,
            "smoothing_nu": self.nu,
            "sample_period": self.sample_period,
            "publish_effort": self.publish_effort,
            "start_from": self.start_from,
            "joint_states_topic": self.joint_states_topic,
            "max_state_age": self.max_state_age,
            "start_delay": self.start_delay,
            "joint_limits_file": self.joint_limits_file,
            "joint_limits": {k: dict(v) for k, v in self.limits_mapping.items()},
        }


MAX_DURATION = 1e4
"""(s) Longest move accepted (a cap: beyond it a plan or an evaluation would not end in useful time)."""
MAX_SAMPLES = 1_000_000
"""Most samples in one trajectory or CSV (duration / sample_period)."""


def parse_duration(value: Any, where: str = "duration") -> float | None:
    """A duration in s (> 0, finite) or ``"auto"`` (None)."""
    if isinstance(value, str):
        if value.strip().lower() == "auto":
            return None
        try:
            value = float(value)
        except ValueError:
            raise ConfigError(f"{where} must be a number of seconds or 'auto', got {_short(value)}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where} must be a number of seconds or 'auto', got {_short(value)}")
    if not math.isfinite(value) or value <= 0:
        raise ConfigError(f"{where} must be finite and > 0 s, got {_short(value)}")
    if value > MAX_DURATION:
        raise ConfigError(f"{where} must be <= {MAX_DURATION:g} s (MAX_DURATION), got {value:g}")
    return float(value)


def _number(value: Any, where: str, positive: bool = False, allow_zero: bool = True) -> float:
    number = yaml_number(value)
    if number is None:
        raise ConfigError(f"{where} must be a number, got {_short(value)}")
    value = number
    if not math.isfinite(value):
        raise ConfigError(f"{where} must be finite, got {_short(value)}")
    if positive and (value < 0 or (value == 0 and not allow_zero)):
        raise ConfigError(f"{where} must be {'> 0' if not allow_zero else '>= 0'}, got {_short(value)}")
    return value


MAX_POSITION = 1e6
"""(rad or m) The largest joint position magnitude a start or goal may have."""


def _numbers(value: Any, where: str) -> tuple[float, ...]:
    if isinstance(value, (int, float, str)) and not isinstance(value, bool):
        value = [value]
    elif isinstance(value, array.array):  # ROS double arrays
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or not value:
        raise ConfigError(f"{where} must be a non-empty list of numbers, got {_short(value)}")
    return tuple(_number(v, f"{where}[{i}]") for i, v in enumerate(value))


def _positions(value: Any, where: str) -> tuple[float, ...]:
    """Joint positions: numbers of magnitude at most :data:`MAX_POSITION`."""
    out = _numbers(value, where)
    far = [q for q in out if abs(q) > MAX_POSITION]
    if far:
        raise ConfigError(f"{where} must be within +-{MAX_POSITION:g} (MAX_POSITION, rad or m), got {far[0]:g}")
    return out


def _names(value: Any, where: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        return tuple(v.strip() for v in value.split(",") if v.strip())
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return tuple(v.strip() for v in value if v.strip())
    raise ConfigError(f"{where} must be a comma-separated string or a list of names, got {_short(value)}")


KNOWN_KEYS = CONFIG_KEYS  # the parameter table's (robust_planner.files.parameters)


def _joint_text(model: Model, names: tuple[str, ...], positions: tuple[float, ...]) -> str:
    """``cart = 1 m, rope = 1 rad`` for error messages."""
    pos = positions * len(names) if len(positions) == 1 else positions
    pairs = list(zip(names, model.joints))
    if len(pos) != len(pairs):  # one per actuated joint
        pairs = [(n, j) for n, j in pairs if j.actuated]
    return ", ".join(f"{n} = {q:g} {model.state_units[model.state_index(j.position)]}" for (n, j), q in zip(pairs, pos))


def model_ref(model: Model) -> str:
    """The reference that loads ``model`` again: built-in name, module, or absolute file path."""
    return model.source.ref if model.source is not None else model.name


def _check_goal(model: Model, goal_state: list[float], parameters: Mapping[str, float], limit: EffortLimit,
                text: str) -> None:
    """The goal (``text``: its joint positions, for the message) is a rest state held within ``limit``, and the
    model's energy measures a residual around it; :class:`ConfigError` otherwise."""
    why = rest_violation(model, goal_state, parameters, limit)
    if why:
        raise ConfigError(f"goal_positions {text} is not a rest state of model {model.name!r}: {why}")
    why = energy_violation(model, goal_state, parameters)
    if why:
        raise ConfigError(f"model {model.name!r} cannot be judged by its energy: {why}")


def _default(params: Mapping[str, Any], name: str) -> Any:
    """``params[name]``, or the parameter table's default (the one source of defaults)."""
    return params.get(name, PLANNER_BY_NAME[name].default)


def from_parameters(params: Mapping[str, Any], source: str = "<parameters>",
                    base_dir: str | Path | None = None) -> PlannerConfig:
    """Validate a ``ros__parameters`` mapping; :class:`ConfigError` names the key.

    A relative model file path is taken relative to ``base_dir`` (the config file's folder).
    """
    pre = f"{source}: "
    params = _flattened(params)
    unknown = set(params) - KNOWN_KEYS
    if unknown:
        raise ConfigError(pre + f"unknown key(s) {', '.join(sorted(unknown))}; known: {', '.join(sorted(KNOWN_KEYS))}")
    try:
        model = get_model(params.get("model", ""), base_dir)
        parameters = model.parameter_values(_model_overrides(model, params))
    except (ConfigError, ModelError) as exc:
        raise ConfigError(pre + str(exc)) from None
    try:
        joint_names = _names(params.get("joint_names", [j.name for j in model.joints]), "joint_names")
        if len(joint_names) != len(model.joints) or len(set(joint_names)) != len(joint_names):
            raise ConfigError(f"joint_names must be {len(model.joints)} distinct names, got {list(joint_names)}")
        start = _positions(_default(params, "start_positions"), "start_positions")
        goal = _positions(_default(params, "goal_positions"), "goal_positions")
        counts = sorted({1, len(model.actuated_joints), len(model.joints)})
        for label, pos in (("start_positions", start), ("goal_positions", goal)):
            if len(pos) not in counts:
                raise ConfigError(f"{label} must have {' or '.join(map(str, counts))} entries (one for all, "
                                  f"one per actuated joint: the others where the model rests, one per joint), "
                                  f"got {len(pos)}")
        goal_state = rest_from_positions(model, goal, parameters)
        rest_from_positions(model, start, parameters)
        duration = parse_duration(_default(params, "duration"))
        robust = _names(_default(params, "robust_parameters"), "robust_parameters")
        parse_terms(model, robust)  # NAME (first order), NAME^2 (second order), NAME@VALUE (plant copy)
        settings = _settings(params, duration)
        limit = settings["effort_limit"]
        limits_file, mapping = _limits_mapping(params, base_dir, model, joint_names)
        joint_limits = parse_joint_limits(model, joint_names, mapping)
        _check_goal(model, goal_state, parameters, joint_limits.effort_limit(limit if limit > 0 else None),
                    _joint_text(model, joint_names, goal))
    except _LimitsFileError:
        raise  # it names its own file
    except (ConfigError, ModelError) as exc:
        raise ConfigError(pre + str(exc)) from None
    return PlannerConfig(model, parameters, joint_names, start, goal, duration, robust,
                         limit if limit > 0 else None, settings["smoothing_nu"], settings["sample_period"],
                         settings["publish_effort"], settings["start_from"], settings["joint_states_topic"],
                         settings["max_state_age"], settings["start_delay"], joint_limits, limits_file, mapping,
                         source)


def _flattened(params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` with ROS's dotted names gathered: ``model_parameters.k`` into ``model_parameters``,
    ``joint_limits.motor.max_velocity`` into ``joint_limits``; identify's record of its estimates dropped
    (``model_parameters`` carries them)."""
    params = dict(params)
    nested = {k.split(".", 1)[1]: params.pop(k) for k in list(params) if k.startswith("model_parameters.")}
    if nested:
        raw = params.get("model_parameters") or {}
        params["model_parameters"] = {**raw, **nested} if isinstance(raw, dict) else raw
    for k in [k for k in params if k == "identified" or k.startswith("identified.")]:
        params.pop(k)
    flat_limits = {k: params.pop(k) for k in list(params) if k.startswith("joint_limits.")}
    if flat_limits:
        params["joint_limits"] = _nested_limits(params.get("joint_limits"), flat_limits)
    return params


def _model_overrides(model: Model, params: Mapping[str, Any]) -> dict[str, float]:
    """The checked ``model_parameters`` overrides: names of the model's, values finite and in its domain."""
    raw = params.get("model_parameters") or {}
    if not isinstance(raw, dict):
        raise ConfigError(f"model_parameters must be a mapping of name: value, got {_short(raw)}")
    values = {}
    for key, val in raw.items():
        if key not in model.param_names:
            raise ConfigError(f"model {model.name!r} has no parameter {key!r} "
                              f"(parameters: {', '.join(model.param_names)})")
        values[key] = _number(val, f"model_parameters.{key}")
        model.check_parameter(key, values[key], f"model_parameters.{key}")
    return values


def _settings(params: Mapping[str, Any], duration: float | None) -> dict[str, Any]:
    """The planner's scalar settings, each checked against the parameter table."""
    out: dict[str, Any] = {}
    for key in ("effort_limit", "smoothing_nu", "sample_period"):
        out[key] = check(key, _number(_default(params, key), key))
    if duration is not None and duration < out["sample_period"]:
        raise ConfigError(f"duration must be at least one sample_period ({out['sample_period']:g} s), "
                          f"got {duration:g} s")
    out["publish_effort"] = check("publish_effort", _default(params, "publish_effort"))
    out["start_from"] = check("start_from", _default(params, "start_from"))
    topic = params.get("joint_states_topic", "/joint_states")
    if not (isinstance(topic, str) and topic.startswith("/") and len(topic) > 1):
        raise ConfigError(f"joint_states_topic must be an absolute topic name, got {_short(topic)}")
    out["joint_states_topic"] = topic
    for key in ("max_state_age", "start_delay"):
        out[key] = check(key, _number(_default(params, key), key))
    return out


class _LimitsFileError(ConfigError):
    """A joint limits file's own error: it names that file, not the config that points to it."""


def _limits_mapping(params: Mapping[str, Any], base_dir: str | Path | None, model: Any,
                    joint_names: Sequence[str]) -> tuple[str, dict[str, Any]]:
    """``joint_limits_file``'s mapping with the config's ``joint_limits`` merged on top, joint by joint.

    The file's limits are checked on the model first, so that an error in them names the file.
    """
    path = check("joint_limits_file", _default(params, "joint_limits_file"))
    merged: dict[str, Any] = {}
    full = Path(path)
    if path:
        full = Path(path) if Path(path).is_absolute() or base_dir is None else Path(base_dir) / path
        merged = {str(k): dict(v) if isinstance(v, dict) else v for k, v in read_joint_limits_file(full).items()}
        try:
            parse_joint_limits(model, joint_names, merged)
        except (ConfigError, ModelError) as exc:
            raise _LimitsFileError(f"{full}: {exc}") from None
    own = params.get("joint_limits") or {}
    if not isinstance(own, dict):
        raise ConfigError(f"joint_limits must be a mapping of joint names to limits, got {_short(own)}")
    for name, fields in own.items():
        if isinstance(fields, dict) and isinstance(merged.get(str(name)), dict):
            merged[str(name)] = {**merged[str(name)], **fields}
        else:
            merged[str(name)] = fields
    return str(full) if path else "", merged


def _nested_limits(base: Any, flat: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {k: dict(v) for k, v in (base or {}).items() if isinstance(v, dict)} \
        if isinstance(base, dict) else {}
    for key, value in flat.items():
        parts = key.split(".")
        if len(parts) != 3:
            raise ConfigError(f"{key}: expected joint_limits.JOINT.FIELD")
        out.setdefault(parts[1], {})[parts[2]] = value
    return out


def _merged(*layers: Mapping[str, Any]) -> dict[str, Any]:
    """Parameter layers, later ones winning; ``model_parameters`` mappings merged by name."""
    out: dict[str, Any] = {}
    for layer in layers:
        for key, value in layer.items():
            if key in ("model_parameters", "joint_limits") and isinstance(value, dict) and isinstance(out.get(key), dict):
                out[key] = {**out[key], **value}
            else:
                out[key] = value
    return out


def load_config(path: str | Path, node: str = "planner_node") -> PlannerConfig:
    """Read a ROS 2 parameter file and return the validated config of ``node``.

    As ROS 2 reads a params file: the ``/**`` section (every node) applies first, with the keys a planner
    knows (others are for other nodes, as the plant's ``mode``), then ``node``'s own section (``node`` or
    ``/node``) on top, ``model_parameters`` merged by name. A file with neither is read from its only section.
    """
    path = Path(path)
    text = read_text(path, "config file", ConfigError)
    try:
        doc = yaml.safe_load(text)
    except ValueError as exc:  # e.g. an integer of thousands of digits: Python refuses to convert it
        raise ConfigError(f"{path}: a value in it cannot be read: {' '.join(str(exc).split())[:120]}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise ConfigError(f"{path}: malformed YAML{where}: {problem}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a mapping of node names to ros__parameters")
    sections = {k: v for k, v in doc.items() if isinstance(v, dict) and isinstance(v.get("ros__parameters"), dict)}
    own = [sections[k]["ros__parameters"] for k in (node, f"/{node}") if k in sections]
    if "/**" in sections or own:
        shared = {k: v for k, v in sections.get("/**", {}).get("ros__parameters", {}).items()
                  if k in KNOWN_KEYS or k.startswith(("model_parameters.", "joint_limits.", "identified."))}
        return from_parameters(_merged(shared, *own), str(path), path.parent)
    if len(sections) == 1:
        return from_parameters(next(iter(sections.values()))["ros__parameters"], str(path), path.parent)
    raise ConfigError(f"{path}: no ros__parameters section for {node!r} (found: {', '.join(map(str, doc)) or 'none'})")




def overlay(cfg: PlannerConfig, path: str | Path, node: str = "planner_node") -> PlannerConfig:
    """``cfg`` with a params fragment on top (its ``/**`` and ``node`` sections, as a params file; e.g. the
    fragment ``robust-planner identify --out`` writes); :class:`ConfigError` names the file."""
    path = Path(path)
    text = read_text(path, "overlay file", ConfigError)
    try:
        doc = yaml.safe_load(text)
    except (yaml.YAMLError, ValueError) as exc:
        raise ConfigError(f"{path}: malformed YAML: {' '.join(str(exc).split())[:120]}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a params file (NODE: {{ros__parameters: ...}})")
    layers = [doc[k]["ros__parameters"] for k in ("/**", node, f"/{node}")
              if isinstance(doc.get(k), dict) and isinstance(doc[k].get("ros__parameters"), dict)]
    if not layers:
        raise ConfigError(f"{path}: no ros__parameters section for {node!r} or /**")
    merged = _merged(cfg.as_parameters(), *layers)
    try:
        return from_parameters(merged, str(path), path.parent)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
