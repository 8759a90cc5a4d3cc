"""``robust-planner demo``: the ROS demo session."""
from __future__ import annotations

import argparse
from typing import Any

from ..errors import PlanInputError

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """The ``demo`` subcommand's arguments."""
    dm = sub.add_parser("demo", help="ROS demo: planner + k = 1.3 plant, nominal then robust move")
    dm.add_argument("--mode", choices=["torque", "position"], default="torque",
                    help="the plant's execution: effort open loop (the planner publishes effort) or position loop")
    dm.add_argument("--true-k", type=float, default=1.3, help="the simulated plant's true stiffness k (N m/rad); "
                                                              "the planner assumes 1.0")
    dm.add_argument("--settle", type=float, default=10.0, help="seconds after each move over which the plant "
                                                               "measures the residual vibration")
    dm.add_argument("--real-time", action="store_true", help="run the plant in real time (default: sim time)")
    dm.add_argument("--bag", help="record the session into this bag folder "
                                  "(default: out/demo_<date>_<time>; 'none' records nothing)")


def run(args: argparse.Namespace) -> int:
    from ..ros.launcher import demo

    import time
    from pathlib import Path

    import math

    if not (math.isfinite(args.true_k) and args.true_k > 0):
        raise PlanInputError(f"--true-k must be finite and > 0 (N m/rad), got {args.true_k!r}")
    if not (math.isfinite(args.settle) and 0.01 <= args.settle <= 600.0):
        raise PlanInputError(f"--settle must be in [0.01, 600] s (the plant's settle_time), got {args.settle!r}")
    if args.bag and args.bag.strip().lower() == "none":
        bag = None
    else:
        bag = Path(args.bag or time.strftime("out/demo_%Y%m%d_%H%M%S")).absolute()
        if args.bag is not None and not bag.parent.is_dir():
            raise PlanInputError(f"--bag {args.bag}: folder {bag.parent} does not exist")
    return demo(args.mode, args.true_k, args.settle, not args.real_time, bag=bag)
