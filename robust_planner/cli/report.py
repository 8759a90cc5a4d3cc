"""``robust-planner report``: offline report of a recorded bag."""
from __future__ import annotations

import argparse
import functools
from typing import Any

from ..errors import PlanInputError
from .common import add_budget_options, check_settle

from .bag import MERGE_HELP
__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """The ``report`` subcommand's arguments."""
    rp = sub.add_parser("report", help="offline report of a bag: every move, its residual vibration, plots")
    add_budget_options(rp)
    rp.add_argument("bag", help="bag folder (rosbag2 layout, MCAP) recorded by recorder_node or ros2 bag")
    rp.add_argument("--out", help="folder for report.json and one PNG per move")
    rp.add_argument("--merge", action="store_true", help=MERGE_HELP)
    rp.add_argument("--settle", type=float, default=10.0, help="settle window after tf in s")
    rp.add_argument("--model", metavar="FILE", help="the user model file of the recorded session (for its energy)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..util.outputs import Outputs
    from ..analysis.report import analyse, find_moves, format_table

    check_settle(args.settle)
    out = Path(args.out) if args.out else None
    if out is not None:
        if out.exists() and not out.is_dir():
            raise PlanInputError(f"--out {out} exists and is not a folder")
        Outputs.precheck(out / "report.json", folder=out)
    moves = analyse(find_moves(args.bag, args.merge), args.settle, args.model)
    if not moves:
        raise PlanInputError(f"{args.bag}: the bag holds no move (no message on the planner's joint_trajectory)")
    print(format_table(moves))
    if out is not None:
        files = Outputs(out)
        files.json(out / "report.json", {"bag": args.bag, "settle_s": args.settle, "moves": [
            {"index": mv.index, "params": mv.params, "start": mv.start, **mv.result} for mv in moves]})
        for mv in moves:
            if mv.measured:
                files.add(out / f"move_{mv.index}.png", functools.partial(_plot, mv, args.settle))
        files.commit()
        print(f"wrote {out}/report.json and {sum(1 for mv in moves if mv.measured)} PNGs")
    return 0


def _plot(mv: Any, settle: float, tmp: Any) -> None:
    from ..analysis.report import plot_move

    plot_move(mv, tmp, settle)
