"""``robust-planner evaluate``: residual vibration of a plan file over a plant parameter range."""
from __future__ import annotations

from pathlib import Path

import argparse
from typing import Any

from .common import add_budget_options, check_settle, check_values

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """The ``evaluate`` subcommand's arguments."""
    e = sub.add_parser("evaluate", help="residual vibration of a plan over a parameter range")
    add_budget_options(e)
    e.add_argument("plan", help="PLAN.json written by plan")
    e.add_argument("--param", required=True, help="plant parameter swept (e.g. k)")
    e.add_argument("--range", required=True, metavar="LO:HI:N",
                   help="plant values of --param: N (>= 2) evenly spaced from LO to HI")
    e.add_argument("--mode", choices=["torque", "position"], default="torque",
                   help="execution on the plant: effort open loop, or the motor position loop")
    e.add_argument("--model", metavar="FILE", help="the model file the plan was made with (a plan file never "
                                                  "loads code by itself; built-in models need no --model)")
    e.add_argument("--settle", type=float, default=10.0, help="settle window after tf in s")
    e.add_argument("--out", required=True, help="EVAL.json to write")
    e.add_argument("--plot", help="PNG of residual energy against the parameter")


def run(args: argparse.Namespace) -> int:
    from ..methods.evaluation import parse_range, sweep
    from ..util.outputs import Outputs
    from ..files.planio import read_plan
    from ..analysis.plotting import param_label, plot_sweep

    Outputs.precheck(args.out, args.plot)
    prof = read_plan(args.plan, args.model)
    prof.model.param(args.param)
    values = parse_range(args.range)
    check_settle(args.settle)
    check_values(prof.model, args.param, values, "--range")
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
        files.add(args.plot, lambda tmp: plot_sweep(
            param_label(prof.model, args.param), values, {f"{Path(args.plan).name}, {args.mode} mode":
                                                           [r.residual_energy for r in results]}, tmp,
            title=f"{prof.model.name}: residual energy over {args.param}, {args.mode} mode, settle {args.settle:g} s"))
    files.commit()
    worst = max(results, key=lambda r: r.residual_energy)
    print(f"{len(results)} plants, {args.mode} mode: worst residual energy {worst.residual_energy:.4g} "
          f"at {args.param}={worst.parameters[args.param]:g}; wrote {args.out}")
    return 0
