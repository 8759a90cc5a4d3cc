"""``robust-planner call {plan,plan-motion,move}``: call the running planner node.

* ``plan``: set parameters atomically (``--set``), then ``~/plan`` (std_srvs/Trigger);
* ``plan-motion``: the typed service ``~/plan_motion`` (``--goal``, ``--start``, ``--duration``, ``--robust``,
  ``--effort-limit``, ``--publish``); no parameter of the node changes;
* ``move``: the action ``~/move`` (plan, execute, follow), its feedback on stderr with ``--feedback``, the
  result on stdout; ``--cancel-after S`` cancels it S seconds after it was accepted.

``--json`` prints the typed answer as one JSON object. Exit codes: 0 planned (and, for ``move``, followed to
its end), 1 no plan, busy, or a move aborted or canceled, 2 a bad request or no planner.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from ..errors import PlanInputError

__all__ = ["add_parser", "run"]

_TYPED = ("plan-motion", "move")
_TYPED_OPTIONS = ("goal", "start", "duration", "robust", "effort_limit", "publish", "settle", "cancel_after",
                  "feedback", "json")


def add_parser(sub: Any) -> None:
    """The ``call`` subcommand's arguments."""
    c = sub.add_parser("call", help="call the running planner node (no ros2 CLI needed)")
    c.add_argument("what", choices=["plan", *_TYPED],
                   help="plan: ~/plan with parameters (--set); plan-motion: the typed service ~/plan_motion; move: "
                        "the action ~/move (plan, execute, follow to the measured residual vibration)")
    c.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="plan: planner parameter to set atomically first (repeatable), e.g. robust_parameters=k")
    c.add_argument("--goal", action="append", default=[], metavar="JOINT=POS",
                   help="plan-motion, move: a goal position (repeatable); joints not named keep the node's goal")
    c.add_argument("--start", action="append", default=[], metavar="JOINT=POS",
                   help="plan-motion: a start position at rest (repeatable); none: the node's start rule")
    c.add_argument("--duration", type=float, default=math.nan, help="plan-motion, move: tf in s (0: the shortest "
                                                                   "under the limits; default: the node's)")
    c.add_argument("--robust", default="", help="plan-motion, move: the --robust terms (none: nominal; default: "
                                                "the node's)")
    c.add_argument("--effort-limit", type=float, default=math.nan,
                   help="plan-motion, move: |u| limit (0: none; default: the node's)")
    c.add_argument("--publish", action="store_true", help="plan-motion: also publish the plan on ~/joint_trajectory")
    c.add_argument("--settle", type=float, default=0.0, help="move: the settle window in s (0: 10 s)")
    c.add_argument("--cancel-after", type=float, default=None, metavar="S",
                   help="move: cancel the move S s after it was accepted (the node publishes a stop)")
    c.add_argument("--feedback", action="store_true", help="move: print each feedback message on stderr")
    c.add_argument("--json", action="store_true", help="plan-motion, move: print the answer as one JSON object")
    c.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the planner and its answer")


def _positions(option: str, items: list[str]) -> tuple[list[str], list[float]]:
    names, values = [], []
    for item in items:
        name, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not sep or not name.strip() or not math.isfinite(number):
            raise PlanInputError(f"--{option} expects JOINT=POSITION with a finite number, got {item[:80]!r}")
        names.append(name.strip())
        values.append(number)
    return names, values


def _settings(items: list[str]) -> dict[str, Any]:
    from ..files.parameters import PLANNER_BY_NAME, parse_text

    settings = {}
    for item in items:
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
    return settings


def _check(args: argparse.Namespace) -> None:
    if not (math.isfinite(args.timeout) and 0 < args.timeout <= 3600):
        raise PlanInputError(f"--timeout must be in (0, 3600] s, got {args.timeout!r}")
    defaults = {"goal": [], "start": [], "robust": "", "publish": False, "settle": 0.0,
                "cancel_after": None, "feedback": False, "json": False}
    if args.what == "plan":
        given = [k for k, v in defaults.items() if getattr(args, k) != v] + [
            k for k in ("duration", "effort_limit") if not math.isnan(getattr(args, k))]
        if given:
            raise PlanInputError(f"call plan takes --set only; --{given[0].replace('_', '-')} is for plan-motion "
                                 "and move")
    elif args.set:
        raise PlanInputError(f"call {args.what} changes no parameter; --set is for call plan")
    if args.what == "plan-motion" and (args.settle or args.cancel_after is not None or args.feedback):
        raise PlanInputError("--settle, --cancel-after and --feedback are for call move")
    if args.what == "move" and (args.start or args.publish):
        raise PlanInputError("call move starts from the measured state and always publishes: no --start, --publish")
    if args.cancel_after is not None and not (math.isfinite(args.cancel_after) and args.cancel_after >= 0):
        raise PlanInputError(f"--cancel-after must be >= 0 s, got {args.cancel_after!r}")


def run(args: argparse.Namespace) -> int:
    _check(args)
    try:
        if args.what == "plan":
            from ..ros.client import call_plan

            return call_plan(_settings(args.set), args.timeout)
        return _typed(args)
    except TimeoutError as exc:
        import os

        domain = os.environ.get("ROS_DOMAIN_ID") or "0 (unset)"
        reach = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") or "SUBNET (unset)"
        print(f"robust-planner: error: {exc} (is planner_node running on ROS_DOMAIN_ID {domain}, "
              f"discovery {reach}?)", file=sys.stderr)
        return 2


_FIGURES = ("success", "status", "message", "plan_id", "duration", "cost", "peak_effort", "goal_error",
            "worst_energy", "solve_time")
_MOVE = ("stopped", "stop_message", "joint_names", "residual_peak_to_peak", "residual_energy", "residual_source")


def _as_dict(answer: Any, names: tuple[str, ...]) -> dict[str, Any]:
    out = {}
    for n in names:
        v = getattr(answer, n)
        if isinstance(v, float) and not math.isfinite(v):
            v = None  # JSON has no NaN
        out[n] = list(v) if isinstance(v, (list, tuple)) or hasattr(v, "tolist") else v
    return out


def _typed(args: argparse.Namespace) -> int:
    from ..ros.typed import available

    if available():
        raise PlanInputError(f"the typed interfaces are not installed ({available()}); run robust-planner "
                             "build-interfaces, or use call plan")
    from robust_planner_interfaces.action import Move
    from robust_planner_interfaces.srv import PlanMotion
    from sensor_msgs.msg import JointState

    from ..ros.client import PlannerClient

    goal = JointState()
    goal.name, goal.position = _positions("goal", args.goal)
    client = PlannerClient()
    try:
        if args.what == "plan-motion":
            req = PlanMotion.Request(goal=goal, duration=args.duration, robust_parameters=args.robust,
                                     effort_limit=args.effort_limit, publish=args.publish)
            req.start.name, req.start.position = _positions("start", args.start)
            res = client.plan_motion(req, args.timeout)
            summary = _as_dict(res, _FIGURES) | {"points": len(res.trajectory.points)}
            return _report(args, summary, res.status if not res.success else 0)
        g = Move.Goal(goal=goal, duration=args.duration, robust_parameters=args.robust,
                      effort_limit=args.effort_limit, settle_time=args.settle)
        feedback = (lambda f: print(f"t={f.time:.3f} s tracking error " + ", ".join(
            f"{n} {e:+.2e}" for n, e in zip(f.joint_names, f.tracking_error)), file=sys.stderr)) \
            if args.feedback else None
        status, result = client.move(g, args.timeout, feedback, args.cancel_after)
        if result is None:
            print("robust-planner: failed: the move was rejected (another move is running)", file=sys.stderr)
            return 1
        summary = _as_dict(result, _FIGURES + _MOVE) | {"goal_status": status}
        return _report(args, summary, 0 if result.success else 1)
    finally:
        client.close()


def _report(args: argparse.Namespace, summary: dict[str, Any], failed: int) -> int:
    if args.json:
        print(json.dumps(summary))
    elif summary["success"]:
        print(summary["message"])
        if "residual_source" in summary:
            p2p = ", ".join(f"{n} {v:.5f}" for n, v in zip(summary["joint_names"], summary["residual_peak_to_peak"]))
            print(f"residual peak-to-peak {p2p}; residual energy {summary['residual_energy']:.4e} "
                  f"(from {summary['residual_source']})")
    else:
        print(f"robust-planner: failed: {summary['message']}", file=sys.stderr)
    if summary["success"]:
        return 0
    return 2 if summary["status"] == 2 else 1
