"""Pieces shared by the subcommands: the one-line parser, number parsing, shared checks and caps."""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any, NoReturn

from ..errors import PlanInputError

__all__ = ["MAX_SETTLE", "MAX_SPEC_GRID", "Parser", "floats", "overrides", "check_settle", "check_values",
           "optional_number"]


class _DefaultsFormatter(argparse.HelpFormatter):
    """Help text with each option's default, where it has one worth saying and the text does not say it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (action.option_strings and default not in (None, False, [], argparse.SUPPRESS)
                and "default" not in text.lower()):
            text += " (default: %(default)s)"
        return text


class Parser(argparse.ArgumentParser):
    """The project's parser: errors in one line (exit 2), help with the defaults."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:  # one line, exit 2
        self.exit(2, f"robust-planner: error: {message}\n")


def add_budget_options(parser: argparse.ArgumentParser) -> None:
    """``--timeout`` and ``--model-timeout`` (see :mod:`robust_planner.util.budget`)."""
    from ..util.budget import MODEL_TIMEOUT

    parser.add_argument("--timeout", type=float, default=0.0, metavar="S",
                        help="end the command after S seconds with one line and exit 1, writing nothing "
                             "(default: 0, no limit)")
    parser.add_argument("--model-timeout", type=float, default=MODEL_TIMEOUT, metavar="S",
                        help="budget of a model file's import and of each symbolic derivation; past it the "
                             "command stops with one line, exit 2 (0: none)")


def floats(text: str, what: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise PlanInputError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise PlanInputError(f"{what} must be finite, got {text!r}")
    return vals


def overrides(cfg, items: list[str]) -> dict:
    """``--set NAME=VALUE`` items applied to the config's model parameters."""
    return overrides_for(cfg.model, items, dict(cfg.parameters))


def overrides_for(model, items: list[str], base: dict | None = None) -> dict:
    """``--set NAME=VALUE`` items applied to ``base`` (default: the model's nominal parameters), checked on
    the model's domains."""
    out = dict(base) if base is not None else model.parameter_values()
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise PlanInputError(f"--set expects NAME=VALUE, got {item!r}")
        model.param(name.strip())
        out[name.strip()] = model.check_parameter(name.strip(), floats(value, f"--set {name}")[0], f"--set {name}")
    return out


MAX_SETTLE = 1e4
"""(s) Longest settle window."""
MAX_SPEC_GRID = 1000
"""Most plants in a spec-mode grid."""


def check_settle(settle: float) -> None:
    if not (math.isfinite(settle) and 0 < settle <= MAX_SETTLE):
        raise PlanInputError(f"--settle must be in (0, {MAX_SETTLE:g}] s (MAX_SETTLE), got {settle!r}")


def check_values(model, name: str, values, flag: str) -> None:
    """Every value of a swept parameter lies in the domain the model declares for it."""
    for v in values:
        model.check_parameter(name, float(v), f"{flag} value of {name}")


def optional_number(text: str | None, default: float | None, what: str) -> float | None:
    """A positive number, 'none' (None) or, when not given, ``default``."""
    if text is None:
        return default
    if text.strip().lower() == "none":
        return None
    val = floats(text, what)[0]
    if val <= 0:
        raise PlanInputError(f"{what} must be > 0 or 'none', got {text!r}")
    return val


def add_limit_options(parser: argparse.ArgumentParser, what: str) -> None:
    """``--joint-limits FILE`` and the single-limit options (``--max-velocity JOINT=VALUE``, ...), on top of the
    config's ``joint_limits``; ``what`` says who meets them ("the plan meets")."""
    parser.add_argument("--joint-limits", metavar="FILE", help=f"ros2_control joint_limits.yaml: limits {what} "
                        "as constraints (the config's joint_limits on top)")
    for opt, quantity in (("max-velocity", "velocity"), ("max-acceleration", "acceleration"), ("max-jerk", "jerk"),
                          ("max-effort", "effort")):
        parser.add_argument(f"--{opt}", action="append", default=[], metavar="JOINT=VALUE",
                            help=f"joint limit: |{quantity}| of JOINT (a joint or a model's limit expression), "
                                 "repeatable")
    parser.add_argument("--position-limits", action="append", default=[], metavar="JOINT=LO:HI",
                        help="joint limit: the position of JOINT (or expression, e.g. deflection=-0.12:0.12) in "
                             "[LO, HI]")


def limit_changes(args: argparse.Namespace, cfg) -> dict | None:
    """``--joint-limits`` and the limit options as config changes (None when none is given)."""
    from ..methods.limits import limit_overrides

    opts = (("max_velocity", args.max_velocity, "--max-velocity"), ("max_acceleration", args.max_acceleration,
            "--max-acceleration"), ("max_jerk", args.max_jerk, "--max-jerk"), ("max_effort", args.max_effort,
            "--max-effort"), ("position", args.position_limits, "--position-limits"))
    if args.joint_limits is None and not any(texts for _, texts, _ in opts):
        return None
    mapping = dict(cfg.limits_mapping)
    changes: dict = {}
    if args.joint_limits is not None:
        changes["joint_limits_file"] = str(Path(args.joint_limits).resolve())
    for field_name, texts, option in opts:
        mapping = limit_overrides(mapping, field_name, texts, option)
    changes["joint_limits"] = mapping
    return changes
