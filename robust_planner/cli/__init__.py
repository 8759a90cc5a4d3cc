"""``robust-planner``: machine-readable command line.

Subcommands: ``plan``, ``evaluate``, ``compare``, ``report``, ``identify``, ``replay``, ``bag info``, ``bag recover``,
``demo``, ``call``, ``dds-profile``, ``build-interfaces`` and ``library`` (:data:`COMMANDS`). Their synopsis is in the README, checked against
this parser by ``test/unit/cli/test_synopsis.py``; ``robust-planner COMMAND --help`` gives every option's default.

Exit codes: 0 success; 1 the plan failed (infeasible, not converged or not validated), the result file
saying why where the command writes one; 2 invalid input, known before any work (one-line error on
stderr, nothing written). Every subcommand follows them, compare and demo included.
"""
from __future__ import annotations

import argparse
import sys
from typing import Sequence

from ..util.text import MAX_MESSAGE
from ..errors import InfeasibleError, PlannerError
from . import bag, call, compare, dds, demo, evaluate, identify, interfaces, library, plan, replay, report
from .common import Parser

__all__ = ["main"]

#: subcommand -> its module (each has ``add_parser(sub)`` and ``run(args) -> exit code``)
COMMANDS = {"plan": plan, "evaluate": evaluate, "compare": compare, "report": report, "identify": identify,
            "replay": replay,
            "bag": bag, "demo": demo, "call": call, "dds-profile": dds,
            "build-interfaces": interfaces, "library": library}


def _build_parser() -> argparse.ArgumentParser:
    ap = Parser(prog="robust-planner", description="Robust minimum-effort motion planning.")
    ap.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for module in COMMANDS.values():
        module.add_parser(sub)
    return ap


#: options whose value may start with "-" (a negative number, range or list): "--range -1:1:3"
_SIGNED_VALUES = {"--range", "--spec-range", "--start", "--goal", "--set", "--effort-limit", "--duration",
                  "--start-offset", "--rate"}


def _one_line(text: str) -> str:
    """An error as one line of at most MAX_MESSAGE characters."""
    text = " ".join(text.split())
    return text if len(text) <= MAX_MESSAGE else text[: MAX_MESSAGE - 3] + "..."


def _join_signed_values(argv: Sequence[str]) -> list[str]:
    """``--range -1:1:3`` -> ``--range=-1:1:3``, which argparse would otherwise read as an unknown option."""
    out: list[str] = []
    it = iter(argv)
    for a in it:
        if a in _SIGNED_VALUES:
            nxt = next(it, None)
            if nxt is None:
                out.append(a)
            elif nxt.startswith("-") and not nxt.startswith("--"):
                out.append(f"{a}={nxt}")
            else:
                out += [a, nxt]
        else:
            out.append(a)
    return out



def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("robust_planner")
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "0.1.0 (not installed)"


def _run_budgeted(args: argparse.Namespace) -> int:
    """The subcommand, within its ``--timeout`` and ``--model-timeout`` (where it has them), with progress
    bars when stderr is a terminal."""
    import math

    from ..util.budget import TimeBudgetError, budget, close_tickers, set_model_timeout, set_progress
    from ..errors import PlanInputError

    timeout = getattr(args, "timeout", 0.0) if args.command != "call" else 0.0
    model_timeout = getattr(args, "model_timeout", None)
    for name, value in (("--timeout", timeout), ("--model-timeout", model_timeout)):
        if value is not None and not (math.isfinite(value) and 0 <= value <= 86400):
            raise PlanInputError(f"{name} must be in [0, 86400] s (0: no limit), got {value!r}")
    if model_timeout is not None:
        set_model_timeout(model_timeout)
    set_progress(sys.stderr.isatty())
    try:
        with budget(timeout, lambda: TimeBudgetError(f"{args.command} ran past its --timeout of {timeout:g} s; "
                                                     "nothing was written")):
            return int(COMMANDS[args.command].run(args))
    finally:
        close_tickers()


def main(argv: Sequence[str] | None = None) -> int:
    parser = _build_parser()
    args = parser.parse_args(_join_signed_values(sys.argv[1:] if argv is None else argv))
    if args.command is None:  # a bare `robust-planner`: its usage and subcommands
        parser.print_help()
        return 0
    try:
        return _run_budgeted(args)
    except InfeasibleError as exc:  # the request was valid; no plan meets it, or the solve failed: exit 1
        print(f"robust-planner: failed: {_one_line(str(exc))}", file=sys.stderr)
        return 1
    except PlannerError as exc:
        print(f"robust-planner: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader of our output left (`| head`): nothing more to say
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (OSError, UnicodeError) as exc:  # the filesystem said no: the user's path, one line
        where = getattr(exc, "filename", None)
        reason = getattr(exc, "strerror", None) or str(exc)
        print(f"robust-planner: error: {_one_line(f'{where}: {reason}' if where else reason)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("robust-planner: interrupted", file=sys.stderr)
        return 130
