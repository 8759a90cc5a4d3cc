"""``robust-planner``: machine-readable command line.

Subcommands::

    robust-planner plan CONFIG.yaml [--set NAME=VALUE ...] [--start Q[,Q...]]
        [--goal Q[,Q...]] [--robust NAME[,NAME...]] [--effort-limit X|none]
        [--duration T|auto] --out PLAN.json [--csv PROFILE.csv --sample-period 0.004]
        [--plot PLAN.png]
    robust-planner evaluate PLAN.json --param NAME --range LO:HI:N
        [--mode torque|position] [--settle S] --out EVAL.json [--plot EVAL.png]
    robust-planner compare CONFIG.yaml --param NAME --range LO:HI:N
        [--mode torque|position|both] [--robust NAME[,NAME...]] [--duration T]
        [--effort-limit X] [--set NAME=VALUE ...] [--settle S] --out DIR
    robust-planner report BAG [--out DIR] [--settle S]
    robust-planner replay BAG [--rate R] [--start-offset S] [--loop] [--topics T,...]
        [--remap FROM:=TO ...] [--clock [HZ]] [--delay S]
    robust-planner bag info|recover BAG

Exit codes: 0 success, 1 the plan failed (infeasible or not validated),
2 invalid input (one-line error on stderr, nothing written).
"""
from __future__ import annotations

import argparse
import math
import sys
from typing import Sequence

from .config import MAX_DURATION, MAX_SAMPLES, load_config, parse_duration
from ._text import MAX_MESSAGE
from .errors import BagError, InfeasibleError, PlannerError, PlanInputError

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(2, f"robust-planner: error: {message}\n")


def _floats(text: str, what: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise PlanInputError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise PlanInputError(f"{what} must be finite, got {text!r}")
    return vals


def _build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="robust-planner", description="Robust minimum-effort motion planning.")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("plan", help="plan a motion from a config file")
    p.add_argument("config")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a model parameter (repeatable)")
    p.add_argument("--start", help="joint start positions Q[,Q...] (one for all joints, or one each)")
    p.add_argument("--goal", help="joint goal positions Q[,Q...]")
    p.add_argument("--robust", help="robustness terms TERM[,TERM...]: NAME (first order), NAME^2 (second "
                                    "order), NAME@VALUE (plant copy); omit for the nominal plan")
    p.add_argument("--spec-param", help="spec mode: the uncertain parameter (e.g. k)")
    p.add_argument("--spec-range", metavar="LO:HI", help="spec mode: its range on the plant, e.g. 0.7:1.3")
    p.add_argument("--spec-max-energy", type=float, help="spec mode: residual energy allowed over the range")
    p.add_argument("--spec-mode", choices=["torque", "position"], default="torque",
                   help="spec mode: execution mode of the evaluation")
    p.add_argument("--spec-grid", type=int, default=31, help="spec mode: plants evaluated over the range")
    p.add_argument("--spec-max-duration", type=float, default=20.0, help="spec mode: longest move considered (s)")
    p.add_argument("--spec-methods", help="spec mode: comma-separated methods to try (default all: "
                                          "multi-model, second, first, nominal)")
    p.add_argument("--effort-limit", help="limit on |effort| (model units), or 'none'")
    p.add_argument("--duration", help="tf in s, or 'auto' for the shortest feasible")
    p.add_argument("--nu", type=float, help="saturation smoothing (default 1e-9)")
    p.add_argument("--out", required=True, help="PLAN.json to write")
    p.add_argument("--csv", help="CSV position profile to write")
    p.add_argument("--sample-period", type=float, help="CSV sample period in s (default: config)")
    p.add_argument("--plot", help="PNG of the plan")
    e = sub.add_parser("evaluate", help="residual vibration of a plan over a parameter range")
    e.add_argument("plan")
    e.add_argument("--param", required=True)
    e.add_argument("--range", required=True, metavar="LO:HI:N")
    e.add_argument("--mode", choices=["torque", "position"], default="torque")
    e.add_argument("--model", metavar="FILE", help="the model file the plan was made with (a plan file never "
                                                  "loads code by itself; built-in models need no --model)")
    e.add_argument("--settle", type=float, default=10.0, help="settle window after tf in s")
    e.add_argument("--out", required=True, help="EVAL.json to write")
    e.add_argument("--plot", help="PNG of residual energy against the parameter")
    cp = sub.add_parser("compare", help="robust plan against the nominal plan and ZV / ZVD / EI shapers")
    cp.add_argument("config")
    cp.add_argument("--param", required=True, help="plant parameter swept (e.g. k)")
    cp.add_argument("--range", required=True, metavar="LO:HI:N")
    cp.add_argument("--mode", choices=["torque", "position", "both"], default="torque")
    cp.add_argument("--robust", action="append", metavar="TERM[,TERM...]",
                    help="robustness terms of a robust plan, e.g. k, k^2 or k@0.7,k@1.3; repeat for several "
                         "robust plans (default: the config's, else --param)")
    cp.add_argument("--duration", help="common duration in s of the equal-duration comparison "
                                       "(default: the config's; 'none' skips it)")
    cp.add_argument("--effort-limit", help="effort limit, and common peak of the equal-peak comparison "
                                           "(default: the config's; 'none' skips it)")
    cp.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override a model parameter (repeatable)")
    cp.add_argument("--settle", type=float, default=10.0, help="settle window after tf in s")
    cp.add_argument("--out", required=True, help="folder for compare.md, compare.json and the PNGs")
    rp = sub.add_parser("report", help="offline report of a bag: every move, its residual vibration, plots")
    rp.add_argument("bag")
    rp.add_argument("--out", help="folder for report.json and one PNG per move")
    rp.add_argument("--settle", type=float, default=10.0, help="settle window after tf in s")
    rp.add_argument("--model", metavar="FILE", help="the user model file of the recorded session (for its energy)")
    rl = sub.add_parser("replay", help="republish a bag onto the ROS graph with its timing and QoS")
    rl.add_argument("bag")
    rl.add_argument("--rate", type=float, default=1.0, help="speed factor (2 = twice as fast)")
    rl.add_argument("--start-offset", type=float, default=0.0, help="start this many seconds into the bag")
    rl.add_argument("--loop", action="store_true", help="start over at the end until stopped")
    rl.add_argument("--topics", help="comma-separated recorded topics to replay (default: all)")
    rl.add_argument("--remap", action="append", default=[], metavar="FROM:=TO", help="publish FROM on TO")
    rl.add_argument("--clock", type=float, nargs="?", const=100.0, default=0.0, metavar="HZ",
                    help="publish /clock with the bag time (default 100 Hz when given)")
    rl.add_argument("--delay", type=float, default=None,
                    help="seconds to wait before the first message (default 1, or 0 with --wait-for)")
    rl.add_argument("--wait-for", action="append", default=[], metavar="TOPIC[=N]",
                    help="before the first message, wait for N (default 1) subscribers on TOPIC")
    rl.add_argument("--wait-timeout", type=float, default=10.0, help="seconds --wait-for may take (then exit 2)")
    rl.add_argument("--ack-timeout", type=float, default=30.0,
                    help="seconds to wait at the end until every reliable sample is acknowledged")
    bg = sub.add_parser("bag", help="bag tools: info, recover")
    bg.add_argument("what", choices=["info", "recover"])
    bg.add_argument("bag")
    bg.add_argument("--out", help="recover: the new bag folder (default BAG_recovered beside BAG)")
    bg.add_argument("--in-place", action="store_true",
                    help="recover: replace the damaged files (originals kept as FILE.damaged)")
    dm = sub.add_parser("demo", help="ROS demo: planner + k = 1.3 plant, nominal then robust move")
    dm.add_argument("--mode", choices=["torque", "position"], default="torque")
    dm.add_argument("--true-k", type=float, default=1.3)
    dm.add_argument("--settle", type=float, default=10.0)
    dm.add_argument("--real-time", action="store_true", help="run the plant in real time (default: sim time)")
    dm.add_argument("--bag", help="record the session into this bag folder "
                                  "(default: out/demo_<date>_<time>; 'none' records nothing)")
    c = sub.add_parser("call", help="call the running planner node (no ros2 CLI needed)")
    c.add_argument("what", choices=["plan"])
    c.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="planner parameter to set atomically first (repeatable), e.g. robust_parameters=k")
    c.add_argument("--timeout", type=float, default=120.0)
    return ap


def _cmd_call(args: argparse.Namespace) -> int:
    from .ros.client import call_plan

    if not (math.isfinite(args.timeout) and 0 < args.timeout <= 3600):
        raise PlanInputError(f"--timeout must be in (0, 3600] s, got {args.timeout!r}")
    from .parameters import PLANNER_BY_NAME, parse_text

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
        print(f"robust-planner: error: {exc} (is planner_node running on ROS_DOMAIN_ID "
              f"{__import__('os').environ.get('ROS_DOMAIN_ID')}?)", file=sys.stderr)
        return 2


def _cmd_demo(args: argparse.Namespace) -> int:
    from .ros.launcher import demo

    import time
    from pathlib import Path

    if args.bag and args.bag.strip().lower() == "none":
        bag = None
    else:
        bag = Path(args.bag or time.strftime("out/demo_%Y%m%d_%H%M%S")).absolute()
        if args.bag is not None and not bag.parent.is_dir():
            raise PlanInputError(f"--bag {args.bag}: folder {bag.parent} does not exist")
    return demo(args.mode, args.true_k, args.settle, not args.real_time, bag=bag)


def _overrides(cfg, items: list[str]) -> dict:  # type: ignore[no-untyped-def]
    """``--set NAME=VALUE`` items applied to the config's model parameters."""
    overrides = dict(cfg.parameters)
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise PlanInputError(f"--set expects NAME=VALUE, got {item!r}")
        cfg.model.param(name.strip())
        overrides[name.strip()] = _floats(value, f"--set {name}")[0]
    return overrides


MAX_SETTLE = 1e4
"""(s) Longest settle window."""
MAX_SPEC_GRID = 1000
"""Most plants in a spec-mode grid."""


def _check_settle(settle: float) -> None:
    if not (math.isfinite(settle) and 0 < settle <= MAX_SETTLE):
        raise PlanInputError(f"--settle must be in (0, {MAX_SETTLE:g}] s (MAX_SETTLE), got {settle!r}")


def _check_values(model, name: str, values, flag: str) -> None:  # type: ignore[no-untyped-def]
    """Every value of a swept parameter lies in the domain the model declares for it."""
    for v in values:
        model.check_parameter(name, float(v), f"{flag} value of {name}")


def _optional_number(text: str | None, default: float | None, what: str) -> float | None:
    """A positive number, 'none' (None) or, when not given, ``default``."""
    if text is None:
        return default
    if text.strip().lower() == "none":
        return None
    val = _floats(text, what)[0]
    if val <= 0:
        raise PlanInputError(f"{what} must be > 0 or 'none', got {text!r}")
    return val


def _cmd_compare(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .compare import run_comparison, statements, to_markdown, effort_trace
    from .evaluation import parse_range
    from .outputs import Outputs
    from .plotting import plot_efforts, plot_residuals

    cfg = load_config(args.config)
    if args.set:
        cfg = cfg.with_(model_parameters=_overrides(cfg, args.set))
    model = cfg.model
    model.param(args.param)
    values = parse_range(args.range)
    _check_values(model, args.param, values, "--range")
    _check_settle(args.settle)
    robust = [tuple(n.strip() for n in r.split(",") if n.strip()) for r in args.robust] if args.robust else [
        cfg.robust_terms or (args.param,)]
    if any(not r for r in robust):
        raise PlanInputError("--robust needs at least one term, e.g. --robust k")
    duration = _optional_number(args.duration, cfg.duration, "--duration")
    limit = _optional_number(args.effort_limit, cfg.effort_limit, "--effort-limit")
    modes = ("torque", "position") if args.mode == "both" else (args.mode,)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise PlanInputError(f"--out {out} exists and is not a folder")
    Outputs.precheck(out / "compare.json", folder=out)
    comps = run_comparison(model, cfg.start_state, cfg.goal_state, cfg.parameters, args.param, values, modes,
                           robust, duration, limit, args.settle)
    findings = statements(comps)
    files = Outputs(out)
    title = (f"{model.name}: robust {' / '.join(','.join(r) for r in robust)} against nominal and ZV / ZVD / EI "
             f"over {args.param}")
    files.json(out / "compare.json", {"config": args.config, "model": model.name, "param": args.param,
                                      "robust_parameters": [list(r) for r in robust], "settle_s": args.settle,
                                      "values": values.tolist(), "findings": findings,
                                      "comparisons": [c.to_dict() for c in comps]})
    files.text(out / "compare.md", to_markdown(comps, findings, title))
    unit = model.input_units[model.effort_index]
    for c in comps:
        slug = f"{c.basis.replace(' ', '-')}_{c.mode}"
        ok = [m for m in c.metrics if m.duration == m.duration]
        label = {m.name: f"{m.name}, {m.duration:.3f} s" for m in ok}
        files.add(out / f"residual_{slug}.png", lambda tmp, c=c, ok=ok, label=label: plot_residuals(
            args.param, values, {label[m.name]: m.residual_energy for m in ok},
            {label[m.name]: m.peak_to_peak for m in ok}, tmp, f"{model.name}, {c.mode} mode, {c.basis}",
            (c.lo, c.hi)))
        traces = {label[cmd.name]: effort_trace(cmd.profile, c.mode) for cmd in c.commands if cmd.profile}
        files.add(out / f"effort_{slug}.png", lambda tmp, c=c, traces=traces: plot_efforts(
            traces, tmp, f"{model.effort_input} [{unit}]",
            f"{model.name}, {c.mode} mode, {c.basis}: effort on the nominal plant"))
    files.commit()
    for c in comps:
        best = min((m for m in c.metrics if m.duration == m.duration), key=lambda m: m.worst_energy)
        print(f"{c.mode} mode, {c.basis}: lowest worst-case residual energy {best.worst_energy:.3g} "
              f"({best.name}, {best.duration:.3f} s)")
    for f in findings:
        print(f"  {f}")
    print(f"wrote {out}/compare.md, compare.json and {2 * len(comps)} PNGs")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .outputs import Outputs
    from .report import analyse, find_moves, format_table, plot_move

    _check_settle(args.settle)
    out = Path(args.out) if args.out else None
    if out is not None:
        if out.exists() and not out.is_dir():
            raise PlanInputError(f"--out {out} exists and is not a folder")
        Outputs.precheck(out / "report.json", folder=out)
    moves = analyse(find_moves(args.bag), args.settle, args.model)
    if not moves:
        raise PlanInputError(f"{args.bag}: the bag holds no move (no message on the planner's joint_trajectory)")
    print(format_table(moves))
    if out is not None:
        files = Outputs(out)
        files.json(out / "report.json", {"bag": args.bag, "settle_s": args.settle, "moves": [
            {"index": mv.index, "params": mv.params, "start": mv.start, **mv.result} for mv in moves]})
        for mv in moves:
            if mv.measured:
                files.add(out / f"move_{mv.index}.png", lambda tmp, mv=mv: plot_move(mv, tmp, args.settle))
        files.commit()
        print(f"wrote {out}/report.json and {sum(1 for mv in moves if mv.measured)} PNGs")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from .ros.replay import ReplayOptions, parse_remaps, parse_wait_for, replay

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
                                   args.ack_timeout))
    return 0


def _cmd_bag(args: argparse.Namespace) -> int:
    from .bag.reader import BagReader, corrupt_message
    from .bag.recover import recover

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


def _method_dict(r) -> dict:  # type: ignore[no-untyped-def]
    return {"method": r.name, "robust_parameters": list(r.terms), "met": r.met, "duration": r.duration,
            "worst_energy": r.worst_energy, "worst_at": r.worst_at, "peak_effort": r.peak_effort,
            "probes": r.probes, "message": r.message}


def _plan_spec(args: argparse.Namespace, cfg) -> int:  # type: ignore[no-untyped-def]
    """``plan --spec-...``: the shortest plan whose worst case over the range meets the spec."""
    from .planio import plan_to_dict
    from .spec import Spec, search

    if args.spec_param is None or args.spec_range is None or args.spec_max_energy is None:
        raise PlanInputError("spec mode needs --spec-param, --spec-range LO:HI and --spec-max-energy together")
    if args.robust is not None:
        raise PlanInputError("--robust and spec mode exclude each other: the spec mode chooses the method")
    if cfg.duration is not None:
        raise PlanInputError(f"spec mode finds the duration: give --duration auto, not {cfg.duration:g}")
    if cfg.effort_limit is None:
        raise PlanInputError("spec mode needs an effort limit (--effort-limit X)")
    lo_hi = args.spec_range.split(":")
    if len(lo_hi) != 2:
        raise PlanInputError(f"--spec-range must be LO:HI (e.g. 0.7:1.3), got {args.spec_range!r}")
    lo, hi = _floats(lo_hi[0], "--spec-range")[0], _floats(lo_hi[1], "--spec-range")[0]
    _check_values(cfg.model, args.spec_param, (lo, hi), "--spec-range")
    if not 3 <= args.spec_grid <= MAX_SPEC_GRID:
        raise PlanInputError(f"--spec-grid must be in [3, {MAX_SPEC_GRID}] (MAX_SPEC_GRID), got {args.spec_grid}")
    if not (math.isfinite(args.spec_max_duration) and 0 < args.spec_max_duration <= MAX_DURATION):
        raise PlanInputError(f"--spec-max-duration must be in (0, {MAX_DURATION:g}] s (MAX_DURATION), "
                             f"got {args.spec_max_duration!r}")
    if not (math.isfinite(args.spec_max_energy) and args.spec_max_energy > 0):
        raise PlanInputError(f"--spec-max-energy must be finite and > 0, got {args.spec_max_energy!r}")
    only = [m.strip() for m in args.spec_methods.split(",")] if args.spec_methods else None
    spec = Spec(args.spec_param, lo, hi, float(args.spec_max_energy), cfg.effort_limit, args.spec_mode,
                args.spec_grid, float(args.spec_max_duration))
    result = search(cfg.model, cfg.start_state, cfg.goal_state, cfg.parameters, spec, only)
    report = {"param": spec.param, "range": [spec.lo, spec.hi], "max_energy": spec.max_energy,
              "effort_limit": spec.effort_limit, "mode": spec.mode, "grid": spec.grid, "max_duration": spec.t_max,
              "success": result.success, "message": result.message, "solve_time_s": result.solve_time_s,
              "chosen": _method_dict(result.method) if result.method else None,
              "runners_up": [_method_dict(r) for r in result.runners_up]}
    for r in ([result.method] if result.method else []) + result.runners_up:
        state = f"{r.duration:.3f} s" if r.met else "not met"
        worst = f"worst {r.worst_energy:.3g} at {spec.param}={r.worst_at:g}" if math.isfinite(r.worst_energy) else ""
        print(f"  {r.name:<28} {state:>10}  {worst}  ({r.message})")
    if not result.success:
        _plan_files(args, cfg, {"success": False, "message": result.message, "spec": report}, None)
        print(f"robust-planner: spec not met: {result.message}", file=sys.stderr)
        return 1
    res = result.plan
    assert res is not None
    data = plan_to_dict(res)
    data["spec"] = report
    _plan_files(args, cfg, data, res)
    print(f"chosen: {result.message} (spec: residual energy <= {spec.max_energy:g} for {spec.param} in "
          f"[{spec.lo:g}, {spec.hi:g}], |u| <= {spec.effort_limit:g}; searched in {result.solve_time_s:.1f} s)")
    print(res.summary())
    return 0


def _plan_files(args: argparse.Namespace, cfg, data: dict, res) -> None:  # type: ignore[no-untyped-def]
    """PLAN.json, and for a successful plan the CSV and the PNG, all or nothing."""
    from .outputs import Outputs
    from .planio import csv_text
    from .plotting import plot_plan
    from .profile import sample

    out = Outputs()
    out.json(args.out, data)
    if res is not None and res.success:
        prof = res.profile()
        if args.csv and res.duration / cfg.sample_period > MAX_SAMPLES:
            raise PlanInputError(f"--csv: {res.duration:g} s at {cfg.sample_period:g} s is more than {MAX_SAMPLES} "
                                 "samples (MAX_SAMPLES); give a longer --sample-period")
        if args.csv:
            out.text(args.csv, csv_text(sample(prof, cfg.sample_period, list(cfg.joint_names)),
                                        actuated=[j.actuated for j in cfg.model.joints]))
        if args.plot:
            out.add(args.plot, lambda tmp: plot_plan(prof, tmp))
    out.commit()


def _cmd_plan(args: argparse.Namespace) -> int:
    from .outputs import Outputs
    from .planio import plan_to_dict

    Outputs.precheck(args.out, args.csv, args.plot)
    cfg = load_config(args.config)
    changes: dict = {}
    if args.set:
        changes["model_parameters"] = _overrides(cfg, args.set)
    if args.start is not None:
        changes["start_positions"] = _floats(args.start, "--start")
    if args.goal is not None:
        changes["goal_positions"] = _floats(args.goal, "--goal")
    if args.robust is not None:
        changes["robust_parameters"] = args.robust
    if args.effort_limit is not None:
        lim = _optional_number(args.effort_limit, None, "--effort-limit")
        changes["effort_limit"] = 0.0 if lim is None else lim
    if args.duration is not None:
        changes["duration"] = "auto" if parse_duration(args.duration, "--duration") is None else float(args.duration)
    if args.nu is not None:
        changes["smoothing_nu"] = args.nu
    if args.sample_period is not None:
        changes["sample_period"] = args.sample_period
    if changes:
        cfg = cfg.with_(**changes)
    spec_args = (args.spec_param, args.spec_range, args.spec_max_energy)
    if any(a is not None for a in spec_args):
        return _plan_spec(args, cfg)
    try:
        res = cfg.plan()
    except InfeasibleError as exc:  # no duration meets the limit: a failed plan, said in PLAN.json
        _plan_files(args, cfg, {"format": "robust_planner.plan/1", "success": False, "status": 1,
                                "message": str(exc), "model": cfg.model.name}, None)
        print(f"robust-planner: plan failed: {exc}", file=sys.stderr)
        return 1
    _plan_files(args, cfg, plan_to_dict(res), res)
    if not res.success:
        print(f"robust-planner: plan failed: {res.message}", file=sys.stderr)
        return 1
    print(res.summary())
    for d in res.conditions.dropped if res.conditions else []:
        print(f"  {d.kind}: {d.reason}")
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from .evaluation import parse_range, sweep
    from .outputs import Outputs
    from .planio import read_plan
    from .plotting import plot_sweep

    Outputs.precheck(args.out, args.plot)
    prof = read_plan(args.plan, args.model)
    prof.model.param(args.param)
    values = parse_range(args.range)
    _check_settle(args.settle)
    _check_values(prof.model, args.param, values, "--range")
    results = sweep(prof, (args.param, values), args.mode, args.settle)
    out = {
        "plan": args.plan,
        "model": prof.model.name,
        "param": args.param,
        "mode": args.mode,
        "settle_s": args.settle,
        "values": values.tolist(),
        "results": [
            {"value": float(v), "residual_energy": r.residual_energy, "peak": r.peak,
             "peak_to_peak": r.peak_to_peak, "end_error": r.end_error}
            for v, r in zip(values, results)
        ],
    }
    files = Outputs()
    files.json(args.out, out)
    if args.plot:
        files.add(args.plot, lambda tmp: plot_sweep(args.param, values,
                                                    {"plan": [r.residual_energy for r in results]}, tmp))
    files.commit()
    worst = max(results, key=lambda r: r.residual_energy)
    print(f"{len(results)} plants, {args.mode} mode: worst residual energy {worst.residual_energy:.4g} "
          f"at {args.param}={worst.parameters[args.param]:g}; wrote {args.out}")
    return 0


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


def main(argv: Sequence[str] | None = None) -> int:
    args = _build_parser().parse_args(_join_signed_values(sys.argv[1:] if argv is None else argv))
    try:
        if args.command == "plan":
            return _cmd_plan(args)
        if args.command == "demo":
            return _cmd_demo(args)
        if args.command == "call":
            return _cmd_call(args)
        if args.command == "compare":
            return _cmd_compare(args)
        if args.command == "report":
            return _cmd_report(args)
        if args.command == "replay":
            return _cmd_replay(args)
        if args.command == "bag":
            return _cmd_bag(args)
        return _cmd_evaluate(args)
    except PlannerError as exc:
        print(f"robust-planner: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except (OSError, UnicodeError) as exc:  # the filesystem said no: the user's path, one line
        where = getattr(exc, "filename", None)
        reason = getattr(exc, "strerror", None) or str(exc)
        print(f"robust-planner: error: {_one_line(f'{where}: {reason}' if where else reason)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("robust-planner: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
