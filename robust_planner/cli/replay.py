"""``robust-planner replay``: republish a bag onto the ROS graph."""
from __future__ import annotations

import argparse
import math
from typing import Any

from ..errors import PlanInputError

from .bag import MERGE_HELP
__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """The ``replay`` subcommand's arguments."""
    rl = sub.add_parser("replay", help="republish a bag onto the ROS graph with its timing and QoS")
    rl.add_argument("bag", help="bag folder (rosbag2 layout, MCAP)")
    rl.add_argument("--merge", action="store_true", help=MERGE_HELP)
    rl.add_argument("--rate", type=float, default=1.0, help="speed factor (2 = twice as fast)")
    rl.add_argument("--start-offset", type=float, default=0.0, help="start this many seconds into the bag")
    rl.add_argument("--loop", action="store_true", help="start over at the end until stopped")
    rl.add_argument("--topics", help="comma-separated recorded topics to replay (default: all)")
    rl.add_argument("--remap", action="append", default=[], metavar="FROM:=TO", help="publish FROM on TO")
    rl.add_argument("--clock", type=float, nargs="?", const=100.0, default=0.0, metavar="HZ",
                    help="publish /clock with the bag time (default 100 Hz when given)")
    rl.add_argument("--delay", type=float, default=None,
                    help="seconds to wait after the subscribers are matched, before the first message (default 0)")
    rl.add_argument("--wait-for", action="append", default=[], metavar="TOPIC[=N]",
                    help="before the first message, wait for N (default 1) subscribers on TOPIC")
    rl.add_argument("--wait-timeout", type=float, default=10.0, help="seconds the wait for subscribers may take: past it --wait-for exits 2 with nothing published, "
                         "the wait for the graph's subscribers warns and replays")
    rl.add_argument("--ack-timeout", type=float, default=30.0,
                    help="seconds to wait at the end until every reliable sample is acknowledged")


def run(args: argparse.Namespace) -> int:
    from ..ros.replay import ReplayOptions, parse_remaps, parse_wait_for, replay

    topics = [t.strip() for t in args.topics.split(",") if t.strip()] if args.topics else None
    for name, v, lo, hi in (("--rate", args.rate, 1e-3, 1e3), ("--start-offset", args.start_offset, 0.0, 1e9),
                            ("--clock", args.clock, 0.0, 1e3), ("--delay", args.delay, 0.0, 600.0),
                            ("--wait-timeout", args.wait_timeout, 0.0, 3600.0),
                            ("--ack-timeout", args.ack_timeout, 0.0, 3600.0)):
        if v is None:
            continue
        if not (math.isfinite(v) and lo <= v <= hi) or (name == "--rate" and v <= 0):
            raise PlanInputError(f"{name} must be in [{lo:g}, {hi:g}], got {v!r}")
    replay(args.bag, ReplayOptions(args.rate, args.start_offset, args.loop, topics, parse_remaps(args.remap),
                                   args.clock, args.delay, parse_wait_for(args.wait_for), args.wait_timeout,
                                   args.ack_timeout, args.merge))
    return 0
