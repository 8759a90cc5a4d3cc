"""``robust-planner bag info|recover``: inspect and repair bags."""
from __future__ import annotations

import argparse
from typing import Any

from ..errors import BagError, PlanInputError

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """The ``bag`` subcommand's arguments."""
    bg = sub.add_parser("bag", help="bag tools: info, recover", description="Inspect (info) or repair (recover) a bag.")
    tools = bg.add_subparsers(dest="what", metavar="TOOL", required=True, parser_class=type(bg))
    info = tools.add_parser("info", help="what a bag holds, and every fault found in it",
                            description="Print a bag's files, topics, message counts, time range and QoS, after "
                                        "checking every chunk's CRC; a damaged bag is named with its fault (exit 2).")
    info.add_argument("bag", help="bag folder (rosbag2 layout, MCAP)")
    for flag in ("--out", "--in-place"):  # recover's options, refused here with a pointer to recover
        info.add_argument(flag, action="store_true" if flag == "--in-place" else None, help=argparse.SUPPRESS)
    rec = tools.add_parser("recover", help="repair a bag cut short (SIGKILL, power loss) or with corrupt chunks",
                           description="Write a repaired copy of a bag: every complete record is kept, corrupt "
                                       "chunks are dropped and counted, and the summary, indexes and metadata.yaml "
                                       "are written anew.")
    rec.add_argument("bag", help="bag folder (rosbag2 layout, MCAP)")
    rec.add_argument("--out", help="the new bag folder (default: BAG_recovered beside BAG); not with --in-place")
    rec.add_argument("--in-place", action="store_true",
                     help="replace the damaged files (originals kept as FILE.damaged)")


def run(args: argparse.Namespace) -> int:
    from ..bag.reader import BagReader, corrupt_message
    from ..bag.recover import recover

    if args.what == "recover":
        rep = recover(args.bag, out=args.out, in_place=args.in_place)
        for c in rep.corrupt:
            print(f"dropped {c.describe()}")
        for f in rep.cut:
            print(f"{f}: cut short; kept every record up to the last complete one")
        state = "nothing was lost" if rep.complete else \
            f"{len(rep.corrupt)} corrupt chunk(s) dropped, {rep.lost} messages lost" + \
            (f", {len(rep.cut)} file(s) cut short" if rep.cut else "")
        print(f"recovered {rep.messages} messages into {rep.output} ({state}): " +
              ", ".join(f"{t} {n}" for t, n in sorted(rep.per_topic.items())))
        return 0
    if args.out is not None or args.in_place:
        raise PlanInputError("--out and --in-place are options of `bag recover`, not of `bag info`")
    r = BagReader(args.bag)
    print(f"{r.path}: {len(r.files)} file(s), {r.message_count} messages, "
          f"{(r.end_time - r.start_time) / 1e9:.3f} s")
    for t in sorted(r.topics.values(), key=lambda t: t.name):
        q = t.qos[0] if t.qos else {}
        print(f"  {t.name:<34} {t.type:<40} {t.count:>7}  {q.get('reliability', '?')}/{q.get('durability', '?')}")
    bad = r.verify()
    for c in bad:
        print(f"  corrupt: {c.describe()}")
    if bad:
        raise BagError(corrupt_message(r.path, bad))
    print("  every chunk passed its CRC check")
    return 0
