"""``robust-planner bag info|recover``: inspect and repair bags."""
from __future__ import annotations

import argparse
from pathlib import Path
import signal
import sys
from contextlib import contextmanager
from typing import Any, Iterator

from ..errors import BagError, PlanInputError

__all__ = ["add_parser", "run"]


MERGE_HELP = ("read every .mcap file of the folder as one bag, also files its metadata.yaml does not list or "
              "that come from another recording (refused without it)")


def add_parser(sub: Any) -> None:
    """The ``bag`` subcommand's arguments."""
    bg = sub.add_parser("bag", help="bag tools: info, recover", description="Inspect (info) or repair (recover) a bag.")
    tools = bg.add_subparsers(dest="what", metavar="TOOL", required=True, parser_class=type(bg))
    info = tools.add_parser("info", help="what a bag holds, and every fault found in it",
                            description="Print a bag's files, topics, message counts, time range and QoS, after "
                                        "checking every chunk's CRC; a damaged bag is named with its fault (exit 2).")
    info.add_argument("bag", help="bag folder (rosbag2 layout, MCAP)")
    info.add_argument("--merge", action="store_true", help=MERGE_HELP)
    for flag in ("--out", "--in-place"):  # recover's options, refused here with a pointer to recover
        info.add_argument(flag, action="store_true" if flag == "--in-place" else None, help=argparse.SUPPRESS)
    rec = tools.add_parser("recover", help="repair a bag cut short (SIGKILL, power loss) or with corrupt chunks",
                           description="Write a repaired copy of a bag: every complete record is kept, corrupt "
                                       "chunks are dropped and counted, and the summary, indexes and metadata.yaml "
                                       "are written anew.")
    rec.add_argument("bag", help="bag folder (rosbag2 layout, MCAP)")
    rec.add_argument("--merge", action="store_true", help=MERGE_HELP)
    rec.add_argument("--out", help="the new bag folder (default: BAG_recovered beside BAG); not with --in-place")
    rec.add_argument("--in-place", action="store_true",
                     help="replace the damaged files (originals kept as FILE.damaged); a file whose copy would "
                          "hold fewer messages (corrupt chunks) is kept unless --allow-loss")
    rec.add_argument("--allow-loss", action="store_true",
                     help="with --in-place: replace a file even when its copy holds fewer messages")


@contextmanager
def _cleanup_on_signals() -> Iterator[None]:
    """SIGTERM (and SIGHUP) during recover raise like SIGINT does, so its temporary files are removed."""
    def stop(signum: int, _frame: Any) -> None:
        print(f"robust-planner: stopped by {signal.Signals(signum).name}; the recovered copy was not written",
              file=sys.stderr)
        raise SystemExit(128 + signum)  # recover removes its temporaries on the way out

    old = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def run(args: argparse.Namespace) -> int:
    from ..bag.integrity import walked
    from ..bag.reader import BagReader, bag_files, corrupt_message
    from ..bag.recover import recover

    if args.what == "recover":
        with _cleanup_on_signals():
            rep = recover(args.bag, out=args.out, in_place=args.in_place, allow_loss=args.allow_loss,
                          merge=args.merge)
        for line in rep.faults:
            print(f"fault: {line}")
        for line in rep.repaired:
            print(f"repaired: {line}")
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
    try:
        r = BagReader(args.bag, merge=args.merge)
    except BagError:  # no summary to list: say every fault the files have (recover's verdict), then the error
        for line in (line for f in bag_files(Path(args.bag), True) for line in walked(f).faults()):
            print(f"  fault: {line}")
        raise
    print(f"{r.path}: {len(r.files)} file(s), {r.message_count} messages, "
          f"{(r.end_time - r.start_time) / 1e9:.3f} s")
    for t in sorted(r.topics.values(), key=lambda t: t.name):
        q = t.qos[0] if t.qos else {}
        print(f"  {t.name:<34} {t.type:<40} {t.count:>7}  {q.get('reliability', '?')}/{q.get('durability', '?')}")
    walks = [walked(f) for f in r.files]  # the verdict recover acts on
    for line in (line for w in walks for line in w.faults()):
        print(f"  fault: {line}")
    bad = [c for w in walks for c in w.corrupt]
    if bad:
        raise BagError(corrupt_message(r.path, bad))
    if any(w.faults() for w in walks):
        print(f"every message is readable through the summary; `robust-planner bag recover {r.path}` repairs "
              "the faults above without loss")
    print("  every chunk passed its CRC check")
    return 0
