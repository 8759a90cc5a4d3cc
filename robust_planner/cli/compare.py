"""``robust-planner compare``: robust plans against the nominal plan and input shapers."""
from __future__ import annotations

import argparse
import functools
from typing import Any

from ..errors import PlanInputError
from .common import (add_budget_options, add_limit_options, check_settle, check_values, limit_changes,
                     optional_number, overrides)

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """The ``compare`` subcommand's arguments."""
    cp = sub.add_parser("compare", help="robust plan against the nominal plan and input shapers (ZV, ZVD, MZV, EI, 2- and 3-hump EI, SI), every mode, damped")
    add_budget_options(cp)
    cp.add_argument("config", help="planning configuration (a ROS 2 params file, as for plan)")
    cp.add_argument("--param", required=True, help="plant parameter swept (e.g. k)")
    cp.add_argument("--range", required=True, metavar="LO:HI:N",
                    help="plant values of --param: N (>= 2) evenly spaced from LO to HI")
    cp.add_argument("--mode", choices=["torque", "position", "both"], default="torque",
                    help="execution on the plant: effort open loop, the motor position loop, or both")
    cp.add_argument("--robust", action="append", metavar="TERM[,TERM...]",
                    help="robustness terms of a robust plan, e.g. k, k^2 or k@0.7,k@1.3; repeat for several "
                         "robust plans (default: the config's, else --param)")
    cp.add_argument("--duration", help="common duration in s of the equal-duration comparison "
                                       "(default: the config's; 'none' skips it)")
    cp.add_argument("--effort-limit", help="effort limit, and common peak of the equal-peak comparison "
                                           "(default: the config's; 'none' skips it)")
    cp.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override a model parameter (repeatable)")
    add_limit_options(cp, "the plans meet and every command is checked against")
    cp.add_argument("--settle", type=float, default=10.0, help="settle window after tf in s")
    cp.add_argument("--out", required=True, help="folder for compare.md, compare.json and the PNGs")


def _config(args: argparse.Namespace) -> Any:
    """The config with ``--set`` and the limit options applied."""
    from ..files.config import load_config

    cfg = load_config(args.config)
    if args.set:
        cfg = cfg.with_(model_parameters=overrides(cfg, args.set))
    changes = limit_changes(args, cfg)
    return cfg.with_(**changes) if changes is not None else cfg


def run(args: argparse.Namespace) -> int:
    from pathlib import Path
    from ..analysis.compare import CompareRequest, run_comparison, statements, to_markdown, effort_trace
    from ..methods.effort import tightest
    from ..methods.evaluation import parse_range
    from ..util.outputs import Outputs
    from ..analysis.plotting import effort_label, param_label, plot_efforts, plot_residuals, position_unit

    cfg = _config(args)
    model = cfg.model
    model.param(args.param)
    values = parse_range(args.range)
    check_values(model, args.param, values, "--range")
    check_settle(args.settle)
    robust = [tuple(n.strip() for n in r.split(",") if n.strip()) for r in args.robust] if args.robust else [
        cfg.robust_terms or (args.param,)]
    if any(not r for r in robust):
        raise PlanInputError("--robust needs at least one term, e.g. --robust k")
    duration = optional_number(args.duration, cfg.duration, "--duration")
    per_input = cfg.joint_limits.effort_limit(optional_number(args.effort_limit, cfg.effort_limit, "--effort-limit"))
    limit = None if per_input is None else tightest(per_input)  # compare takes one bound for all inputs
    modes = ("torque", "position") if args.mode == "both" else (args.mode,)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise PlanInputError(f"--out {out} exists and is not a folder")
    Outputs.precheck(out / "compare.json", folder=out)
    comps = run_comparison(CompareRequest(model, cfg.start_state, cfg.goal_state, cfg.parameters, args.param, values,
                                          modes, robust, duration, limit, args.settle, cfg.joint_limits))
    findings = statements(comps)
    files = Outputs(out)
    title = (f"{model.name}: robust {' / '.join(','.join(r) for r in robust)} against nominal and input shapers "
             f"over {args.param}")
    files.json(out / "compare.json", {"config": args.config, "model": model.name, "param": args.param,
                                      "joint_limits": cfg.joint_limits.to_dict(),
                                      "robust_parameters": [list(r) for r in robust], "settle_s": args.settle,
                                      "values": values.tolist(), "findings": findings,
                                      "comparisons": [c.to_dict() for c in comps]})
    files.text(out / "compare.md", to_markdown(comps, findings, title))
    for c in comps:
        slug = f"{c.basis.replace(' ', '-')}_{c.mode}"
        ok = [m for m in c.metrics if m.duration == m.duration]
        label = {m.name: f"{m.name}, {m.duration:.3f} s" for m in ok}
        files.add(out / f"residual_{slug}.png", functools.partial(
            plot_residuals, (param_label(model, args.param), values), {label[m.name]: m.residual_energy for m in ok},
            {label[m.name]: m.peak_to_peak for m in ok}, title=f"{model.name}, {c.mode} mode, {c.basis}",
            band=(c.lo, c.hi), unit=position_unit(model)))
        traces = {label[cmd.name]: effort_trace(cmd.profile, c.mode) for cmd in c.commands if cmd.profile}
        files.add(out / f"effort_{slug}.png", functools.partial(
            plot_efforts, traces, ylabel=effort_label(model),
            title=f"{model.name}, {c.mode} mode, {c.basis}: effort on the nominal plant",
            names=list(model.effort_inputs)))
    files.commit()
    for c in comps:
        best = min((m for m in c.metrics if m.duration == m.duration), key=lambda m: m.worst_energy)
        print(f"{c.mode} mode, {c.basis}: lowest worst-case residual energy {best.worst_energy:.3g} "
              f"({best.name}, {best.duration:.3f} s)")
    for f in findings:
        print(f"  {f}")
    print(f"wrote {out}/compare.md, compare.json and {2 * len(comps)} PNGs")
    return 0
