"""``robust-planner build-interfaces``: build the typed interfaces package into this venv (or a prefix)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """The ``build-interfaces`` subcommand's arguments."""
    c = sub.add_parser("build-interfaces", help="build robust_planner_interfaces (PlanMotion, Move) with CMake "
                                                "into this venv, so the nodes serve ~/plan_motion and ~/move",
                       description="Configure, build and install the robust_planner_interfaces package (ament_cmake "
                                   "+ rosidl from PyPI) into PREFIX; the nodes offer the typed service and action "
                                   "once it is importable. Needs cmake and a C compiler.")
    c.add_argument("--prefix", type=Path, default=None, help="install prefix (default: this Python's, sys.prefix)")
    c.add_argument("--jobs", type=int, default=None, help="parallel build jobs (default: the cores)")


def run(args: argparse.Namespace) -> int:
    from ..errors import PlanInputError
    from ..files.interfaces import PACKAGE, InterfaceBuildError, build, fingerprint

    if args.jobs is not None and not 1 <= args.jobs <= 256:
        raise PlanInputError(f"--jobs must be in [1, 256], got {args.jobs}")
    prefix = (args.prefix or Path(sys.prefix)).resolve()
    try:
        build(prefix, args.jobs)
    except InterfaceBuildError as exc:  # CMake's last lines matter here: the whole message, not one line
        print(f"robust-planner: failed: {exc}", file=sys.stderr)
        return 1
    stamp = prefix / "share" / PACKAGE / "robust_planner.stamp"
    stamp.write_text(fingerprint() + "\n")
    print(f"built {PACKAGE} into {prefix}")
    return 0
