"""A motion library's SPEC.yaml: what to plan, checked whole before any work.

::

    config: flexible_joint.yaml    # relative to this file, else a config shipped with the package
    stations:                      # named rest positions: one number (every joint), a list (one per
      home: 0.0                    # joint, in the config's joint order) or a mapping of every joint
      a: [0.3, 0.3]
      b: {motor: 0.6, link: 0.6}
    moves: all                     # every ordered pair of stations, or a list of [from, to] pairs
    variants:                      # model parameters per variant (a payload class, a stiffness)
      light: {J2: 0.8}
      heavy: {J2: 1.2}
    limits:                        # joint_limits per variant (ros2_control style, over the config's)
      slow: {motor: {has_velocity_limits: true, max_velocity: 0.5}}
    request:                       # what every entry asks for (the planner's parameters)
      duration: auto               # s, or auto (the shortest under the effort limit)
      robust: k                    # robust_parameters (the --robust syntax); "" = nominal
      effort_limit: 2.5            # 0 = none

``variants`` and ``limits`` are optional (the config's values, one variant each). The entries are the
product moves x variants x limits, each one complete planner configuration
(:class:`~robust_planner.files.config.PlannerConfig`, planned from its start positions): every entry is one
request of the one planning interface. Every fault is a :class:`~robust_planner.errors.ConfigError` of one
line naming the file and the item: an unknown key, station, joint or parameter, a duplicate name, an empty
grid, a goal that is not a rest state.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ..errors import ConfigError, PlannerError
from ..files.config import PlannerConfig, load_config
from ..files.resources import config_file
from ..util.inputs import read_text
from ..util.text import yaml_fault, yaml_number

__all__ = ["LibraryEntry", "LibrarySpec", "load_spec", "MAX_ENTRIES"]

MAX_ENTRIES = 100_000
"""Most entries one SPEC may make (moves x variants x limits)."""
KEYS = ("config", "stations", "moves", "variants", "limits", "request")
REQUEST_KEYS = {"duration": "duration", "robust": "robust_parameters", "effort_limit": "effort_limit"}


@dataclass(frozen=True)
class LibraryEntry:
    """One entry: a named move of one variant under one limit set, as a complete configuration."""

    name: str
    """``FROM>TO``, then ``/VARIANT`` and ``/LIMITS`` when the SPEC names variants or limits."""
    start: str
    goal: str
    variant: str
    limits: str
    config: PlannerConfig


@dataclass(frozen=True)
class LibrarySpec:
    path: Path
    config: PlannerConfig
    """The base configuration (the SPEC's ``config``)."""
    stations: dict[str, list[float]]
    entries: list[LibraryEntry]


class _UniqueLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping (YAML takes the last silently)."""


def _mapping(loader: _UniqueLoader, node: yaml.MappingNode) -> dict:
    seen: set = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node)
        if key in seen:
            raise ConfigError(f"duplicate name {key!r} at line {key_node.start_mark.line + 1}")
        seen.add(key)
    return loader.construct_mapping(node)


_UniqueLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def load_spec(path: str | Path) -> LibrarySpec:
    """Read and check SPEC.yaml: every entry built and validated as a configuration; nothing planned."""
    path = Path(path)
    text = read_text(path, "library spec", ConfigError)
    try:
        doc = yaml.load(text, Loader=_UniqueLoader)  # noqa: S506 - a SafeLoader subclass
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: an integer of thousands of digits
        raise ConfigError(f"{path}: {yaml_fault(exc)}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a mapping with {', '.join(KEYS)}")
    unknown = sorted(str(k) for k in doc if k not in KEYS)
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) {', '.join(unknown)}; known: {', '.join(KEYS)}")
    for key in ("config", "stations", "request"):
        if key not in doc:
            raise ConfigError(f"{path}: missing {key!r}")
    try:
        base = load_config(_config_path(path, doc["config"]))
        stations = {name: _station(base, name, value) for name, value in _named(doc, "stations").items()}
        moves = _moves(doc.get("moves", "all"), stations)
        variants = _variants(base, doc)
        limits = _named(doc, "limits", optional=True) or {"": {}}
        request = _request(doc["request"])
        entries = _entries(base, stations, moves, variants, limits, request)
    except PlannerError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return LibrarySpec(path, base, stations, entries)


def _config_path(spec: Path, value: Any) -> Path:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"config: expected a file name, got {value!r}")
    here = (spec.parent / value).expanduser()
    return here if here.exists() or Path(value).is_absolute() else config_file(value)


def _named(doc: dict, key: str, optional: bool = False) -> dict[str, Any]:
    """``doc[key]``: a non-empty mapping of names (str) to values."""
    value = doc.get(key)
    if value is None and optional:
        return {}
    if not isinstance(value, dict) or not value:
        raise ConfigError(f"{key}: expected a non-empty mapping of names, got {value!r} (an empty grid)")
    bad = [n for n in value if not isinstance(n, str) or not n or any(c in n for c in "/>") or n != n.strip()]
    if bad:
        raise ConfigError(f"{key}: names must be non-empty text without '/' or '>', got {bad[0]!r}")
    return value


def _station(base: PlannerConfig, name: str, value: Any) -> list[float]:
    """A station's positions, one per joint of ``base``."""
    joints = list(base.joint_names)
    if isinstance(value, dict):
        unknown = [j for j in value if j not in joints]
        missing = [j for j in joints if j not in value]
        if unknown or missing:
            what = f"unknown joint {unknown[0]!r}" if unknown else f"joint {missing[0]!r} not given"
            raise ConfigError(f"station {name}: {what} (joints: {', '.join(joints)})")
        value = [value[j] for j in joints]
    values = value if isinstance(value, list) else [value]
    numbers = [yaml_number(v) for v in values]
    if any(v is None for v in numbers) or len(numbers) not in (1, len(joints)):
        raise ConfigError(f"station {name}: expected one number or {len(joints)} ({', '.join(joints)}), "
                          f"got {value!r}")
    out = [float(v) for v in numbers]  # type: ignore[arg-type]
    return out * len(joints) if len(out) == 1 else out


def _moves(value: Any, stations: dict[str, list[float]]) -> list[tuple[str, str]]:
    if value == "all":
        if len(stations) < 2:
            raise ConfigError("moves: all needs at least two stations (an empty grid)")
        return list(itertools.permutations(stations, 2))
    if not isinstance(value, list) or not value:
        raise ConfigError(f"moves: expected 'all' or a non-empty list of [from, to], got {value!r}")
    out: list[tuple[str, str]] = []
    for m in value:
        if not (isinstance(m, list) and len(m) == 2 and all(isinstance(s, str) for s in m)):
            raise ConfigError(f"moves: expected [from, to] station names, got {m!r}")
        unknown = [s for s in m if s not in stations]
        if unknown:
            raise ConfigError(f"moves: unknown station {unknown[0]!r} (stations: {', '.join(stations)})")
        if m[0] == m[1] or tuple(m) in out:
            raise ConfigError(f"moves: {m[0]}>{m[1]} " + ("goes nowhere" if m[0] == m[1] else "is given twice"))
        out.append((m[0], m[1]))
    return out


def _variants(base: PlannerConfig, doc: dict) -> dict[str, dict[str, float]]:
    raw = _named(doc, "variants", optional=True)
    if not raw:
        return {"": {}}
    out = {}
    for name, values in raw.items():
        if not isinstance(values, dict):
            raise ConfigError(f"variants: {name}: expected a mapping of model parameters, got {values!r}")
        unknown = [p for p in values if p not in base.model.param_names]
        if unknown:
            raise ConfigError(f"variants: {name}: unknown parameter {unknown[0]!r} of model {base.model.name!r} "
                              f"(parameters: {', '.join(base.model.param_names)})")
        numbers = {p: yaml_number(v) for p, v in values.items()}
        bad = [p for p, v in numbers.items() if v is None]
        if bad:
            raise ConfigError(f"variants: {name}: {bad[0]} must be a number, got {values[bad[0]]!r}")
        out[name] = {p: float(v) for p, v in numbers.items()}  # type: ignore[arg-type]
    return out


def _request(value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConfigError(f"request: expected a mapping of {', '.join(REQUEST_KEYS)}, got {value!r}")
    unknown = sorted(str(k) for k in value if k not in REQUEST_KEYS)
    if unknown:
        raise ConfigError(f"request: unknown key(s) {', '.join(unknown)}; known: {', '.join(REQUEST_KEYS)}")
    out = {REQUEST_KEYS[k]: v for k, v in value.items()}
    if "robust_parameters" in out and out["robust_parameters"] in (None, "none"):
        out["robust_parameters"] = ""
    return out


def _entries(base: PlannerConfig, stations: dict[str, list[float]], moves: list[tuple[str, str]],
             variants: dict[str, dict[str, float]], limits: dict[str, Any], request: dict[str, Any]) -> list[LibraryEntry]:
    count = len(moves) * len(variants) * len(limits)
    if count > MAX_ENTRIES:
        raise ConfigError(f"{count} entries (moves x variants x limits) is more than {MAX_ENTRIES} (MAX_ENTRIES)")
    entries = []
    for (a, b), (vname, values), (lname, mapping) in itertools.product(moves, variants.items(), limits.items()):
        name = "/".join([f"{a}>{b}"] + [n for n in (vname, lname) if n])
        if not isinstance(mapping, dict):
            raise ConfigError(f"limits: {lname}: expected a joint_limits mapping, got {mapping!r}")
        merged = {**base.limits_mapping, **{j: {**base.limits_mapping.get(j, {}), **(v or {})}
                                            for j, v in mapping.items()}}
        try:
            cfg = base.with_(start_positions=stations[a], goal_positions=stations[b], start_from="parameter",
                             model_parameters={**base.parameters, **values}, joint_limits=merged,
                             joint_limits_file="", **request)
            cfg.request()  # what a plan checks first (auto needs a limit)
        except PlannerError as exc:
            raise ConfigError(f"entry {name}: {exc}") from None
        entries.append(LibraryEntry(name, a, b, vname, lname, cfg))
    return entries
