"""``robust-planner plan``: plan a motion from a config file (fixed duration, auto, or spec mode)."""
from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from ..errors import InfeasibleError, PlanInputError
from .common import (add_budget_options, add_limit_options, check_values, floats, limit_changes, optional_number,
                     overrides, MAX_SPEC_GRID)

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """The ``plan`` subcommand's arguments."""
    p = sub.add_parser("plan", help="plan a motion from a config file")
    add_budget_options(p)
    p.add_argument("config", help="planning configuration: a ROS 2 params file (the planner_node section, "
                                   "over /**), as the planner node takes it")
    p.add_argument("--overlay", action="append", default=[], metavar="FRAGMENT.yaml",
                   help="a params fragment on top of the config, e.g. what `identify --out` writes (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a model parameter (repeatable)")
    p.add_argument("--start", help="joint start positions Q[,Q...] (one for all joints, or one each)")
    p.add_argument("--goal", help="joint goal positions Q[,Q...]")
    p.add_argument("--robust", help="robustness terms TERM[,TERM...]: NAME (first order), NAME^2 (second "
                                    "order), NAME@VALUE (plant copy), NAME=LO:HI (worst case over the range; "
                                    "two make a box; add 'exact' for an exact nominal); omit for the nominal plan")
    p.add_argument("--spec-param", help="spec mode: the uncertain parameter (e.g. k)")
    p.add_argument("--spec-range", metavar="LO:HI", help="spec mode: its range on the plant, e.g. 0.7:1.3")
    p.add_argument("--spec-max-energy", type=float, help="spec mode: residual energy allowed over the range")
    p.add_argument("--spec-mode", choices=["torque", "position"], default="torque",
                   help="spec mode: execution mode of the evaluation")
    p.add_argument("--spec-grid", type=int, default=31, help="spec mode: plants evaluated over the range")
    p.add_argument("--spec-max-duration", type=float, default=20.0, help="spec mode: longest move considered (s)")
    p.add_argument("--spec-methods", help="spec mode: comma-separated methods to try (default all: "
                                          "worst, multi-model, second, first, nominal)")
    p.add_argument("--effort-limit", help="limit on |effort| (model units), or 'none'")
    p.add_argument("--duration", help="tf in s, or 'auto' for the shortest feasible (spec mode: the shortest "
                                      "meeting the spec; a fixed tf: the most robust plan there, if it meets it)")
    add_limit_options(p, "the plan meets")
    p.add_argument("--nu", type=float, help="saturation smoothing (default 1e-9)")
    p.add_argument("--out", required=True, help="PLAN.json to write")
    p.add_argument("--csv", help="CSV position profile to write")
    p.add_argument("--sample-period", type=float, help="CSV sample period in s (default: config)")
    p.add_argument("--plot", help="PNG of the plan")


def run(args: argparse.Namespace) -> int:
    from ..files.config import load_config, overlay, parse_duration
    from ..util.outputs import Outputs
    from ..files.planio import plan_to_dict

    Outputs.precheck(args.out, args.csv, args.plot)
    cfg = load_config(args.config)
    for fragment in args.overlay:
        cfg = overlay(cfg, fragment)
    changes: dict = {}
    if args.set:
        changes["model_parameters"] = overrides(cfg, args.set)
    if args.start is not None:
        changes["start_positions"] = floats(args.start, "--start")
    if args.goal is not None:
        changes["goal_positions"] = floats(args.goal, "--goal")
    if args.robust is not None:
        changes["robust_parameters"] = args.robust
    if args.effort_limit is not None:
        lim = optional_number(args.effort_limit, None, "--effort-limit")
        changes["effort_limit"] = 0.0 if lim is None else lim
    if args.duration is not None:
        changes["duration"] = "auto" if parse_duration(args.duration, "--duration") is None else float(args.duration)
    limits = limit_changes(args, cfg)
    if limits is not None:
        changes.update(limits)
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

def _method_dict(r) -> dict:
    return {"method": r.name, "robust_parameters": list(r.terms), "met": r.met, "duration": r.duration,
            "worst_energy": r.worst_energy, "worst_at": r.worst_at, "peak_effort": r.peak_effort,
            "probes": r.probes, "message": r.message}

def _plan_spec(args: argparse.Namespace, cfg) -> int:
    """``plan --spec-...``: the shortest plan whose worst case over the range meets the spec."""
    from ..files.planio import plan_to_dict
    from ..files.config import MAX_DURATION
    from ..methods.effort import text as effort_text
    from ..methods.spec import Spec, SpecTask, search

    if args.spec_param is None or args.spec_range is None or args.spec_max_energy is None:
        raise PlanInputError("spec mode needs --spec-param, --spec-range LO:HI and --spec-max-energy together")
    if args.robust is not None:
        raise PlanInputError("--robust and spec mode exclude each other: the spec mode chooses the method")
    if args.duration is None and cfg.duration is not None:
        raise PlanInputError(f"spec mode: give --duration auto (the shortest move meeting the spec) or --duration T "
                             f"(the most robust plan at T), not the config's {cfg.duration:g} s")
    if cfg.limit is None:
        raise PlanInputError("spec mode needs an effort limit (--effort-limit X, or max_effort in joint_limits)")
    lo_hi = args.spec_range.split(":")
    if len(lo_hi) != 2:
        raise PlanInputError(f"--spec-range must be LO:HI (e.g. 0.7:1.3), got {args.spec_range!r}")
    lo, hi = floats(lo_hi[0], "--spec-range")[0], floats(lo_hi[1], "--spec-range")[0]
    check_values(cfg.model, args.spec_param, (lo, hi), "--spec-range")
    if not 3 <= args.spec_grid <= MAX_SPEC_GRID:
        raise PlanInputError(f"--spec-grid must be in [3, {MAX_SPEC_GRID}] (MAX_SPEC_GRID), got {args.spec_grid}")
    if not (math.isfinite(args.spec_max_duration) and 0 < args.spec_max_duration <= MAX_DURATION):
        raise PlanInputError(f"--spec-max-duration must be in (0, {MAX_DURATION:g}] s (MAX_DURATION), "
                             f"got {args.spec_max_duration!r}")
    if not (math.isfinite(args.spec_max_energy) and args.spec_max_energy > 0):
        raise PlanInputError(f"--spec-max-energy must be finite and > 0, got {args.spec_max_energy!r}")
    only = [m.strip() for m in args.spec_methods.split(",")] if args.spec_methods else None
    spec = Spec(args.spec_param, lo, hi, float(args.spec_max_energy), cfg.limit, args.spec_mode,
                args.spec_grid, float(args.spec_max_duration), limits=cfg.joint_limits or None)
    result = search(SpecTask(cfg.model, cfg.start_state, cfg.goal_state, cfg.parameters, spec), only,
                    duration=cfg.duration)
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
          f"[{spec.lo:g}, {spec.hi:g}], effort limit {effort_text(cfg.model, spec.effort_limit)}; searched in {result.solve_time_s:.1f} s)")
    print(res.summary())
    return 0

def _plan_files(args: argparse.Namespace, cfg, data: dict, res) -> None:
    """PLAN.json, and for a successful plan the CSV and the PNG, all or nothing."""
    from ..util.outputs import Outputs
    from ..files.config import MAX_SAMPLES
    from ..files.planio import profile_csv
    from ..methods.effort import text as effort_text
    from ..analysis.plotting import plot_plan

    out = Outputs()
    out.json(args.out, data)
    if res is not None and res.success:
        prof = res.profile()
        if args.csv and res.duration / cfg.sample_period > MAX_SAMPLES:
            raise PlanInputError(f"--csv: {res.duration:g} s at {cfg.sample_period:g} s is more than {MAX_SAMPLES} "
                                 "samples (MAX_SAMPLES); give a longer --sample-period")
        if args.csv:
            out.text(args.csv, profile_csv(prof, cfg.sample_period, list(cfg.joint_names)))
        if args.plot:
            limit = f", effort limit {effort_text(cfg.model, res.effort_limit)}" if res.effort_limit else ""
            title = (f"{cfg.model.name}: {'robust ' + ','.join(res.robust_terms) if res.robust_terms else 'nominal'}"
                     f"{limit}, tf = {res.duration:g} s")
            out.add(args.plot, lambda tmp: plot_plan(prof, tmp, title))
    out.commit()
