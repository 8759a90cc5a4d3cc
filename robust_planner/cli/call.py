"""``robust-planner call plan``: call the running planner node."""
from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from ..errors import PlanInputError

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """The ``call`` subcommand's arguments."""
    c = sub.add_parser("call", help="call the running planner node (no ros2 CLI needed)")
    c.add_argument("what", choices=["plan"], help="the call: plan (the planner's ~/plan service)")
    c.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="planner parameter to set atomically first (repeatable), e.g. robust_parameters=k")
    c.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the planner and its answer")


def run(args: argparse.Namespace) -> int:
    from ..ros.client import call_plan

    if not (math.isfinite(args.timeout) and 0 < args.timeout <= 3600):
        raise PlanInputError(f"--timeout must be in (0, 3600] s, got {args.timeout!r}")
    from ..files.parameters import PLANNER_BY_NAME, parse_text

    settings = {}
    for item in args.set:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise PlanInputError(f"--set expects NAME=VALUE, got {item!r}")
        if name not in PLANNER_BY_NAME and not name.startswith("model_parameters."):
            raise PlanInputError(f"--set {name[:60]!r}: not a planner_node parameter (parameters: "
                                 f"{', '.join(PLANNER_BY_NAME)}, model_parameters.NAME)")
        try:
            settings[name] = parse_text(name, value)  # typed by the parameter table
        except ValueError as exc:
            raise PlanInputError(f"--set {exc}") from None
    try:
        return call_plan(settings, args.timeout)
    except TimeoutError as exc:
        import os

        domain = os.environ.get("ROS_DOMAIN_ID") or "0 (unset)"
        reach = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") or "SUBNET (unset)"
        print(f"robust-planner: error: {exc} (is planner_node running on ROS_DOMAIN_ID {domain}, "
              f"discovery {reach}?)", file=sys.stderr)
        return 2
