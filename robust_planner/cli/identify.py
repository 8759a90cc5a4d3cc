"""``robust-planner identify``: model parameters (or the residual vibration's frequency) from a recorded bag."""
from __future__ import annotations

import argparse
import math
from typing import Any

from ..errors import PlanInputError
from .bag import MERGE_HELP
from .common import add_budget_options

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """The ``identify`` subcommand's arguments."""
    p = sub.add_parser("identify", help="identify model parameters from the moves of a bag (nonlinear least "
                                         "squares on the model, confidence intervals), or the residual "
                                         "vibration's frequency and damping (--frequency)")
    add_budget_options(p)
    p.add_argument("bag", help="bag folder recorded by recorder_node (plans and /joint_states)")
    p.add_argument("--model", required=True, help="the plant model: built-in name, module or .py file")
    p.add_argument("--param", help="parameters to identify NAME[,NAME...] (with --frequency: the one parameter "
                                   "the mode's frequency maps to)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="the other parameters' values (default: the model's nominal ones)")
    p.add_argument("--coverage", type=float, default=0.99, help="coverage of the intervals (default 0.99)")
    p.add_argument("--window", type=float, default=None,
                   help="seconds of each move's free vibration used (default: 5 s for the fit, all of it for "
                        "--frequency)")
    p.add_argument("--moves", help="the moves to fit, by index I[,I...] (default: all)")
    p.add_argument("--joint-names", help="the model's joints as /joint_states names them, J[,J...]")
    p.add_argument("--frequency", action="store_true",
                   help="the dominant residual frequency and damping ratio of each joint after each move")
    p.add_argument("--out", metavar="FRAGMENT.yaml", help="YAML fragment for plan (--overlay) and the planner "
                                                          "node (--params-file): model_parameters, identified")
    p.add_argument("--plot", metavar="PNG", help="measured against simulated motion")
    p.add_argument("--merge", action="store_true", help=MERGE_HELP)


def _names(model: Any, text: str | None) -> list[str]:
    if not text:
        raise PlanInputError("identify needs --param NAME[,NAME...] (parameters of the model)")
    names = [n.strip() for n in text.split(",") if n.strip()]
    for n in names:
        if n not in model.param_names:
            raise PlanInputError(f"--param: model {model.name!r} has no parameter {n!r} "
                                 f"(parameters: {', '.join(model.param_names)})")
    if len(set(names)) != len(names):
        raise PlanInputError(f"--param: a parameter is named twice: {text!r}")
    return names


def _checks(args: argparse.Namespace) -> None:
    if not (math.isfinite(args.coverage) and 0.5 <= args.coverage < 1.0):
        raise PlanInputError(f"--coverage must be in [0.5, 1), got {args.coverage!r}")
    if args.window is not None and not (math.isfinite(args.window) and 0.0 <= args.window <= 600.0):
        raise PlanInputError(f"--window must be in [0, 600] s, got {args.window!r}")


def _selected(moves: list, text: str | None, bag: str) -> list:
    if not moves:
        raise PlanInputError(f"{bag}: the bag holds no move (no message on the planner's joint_trajectory)")
    if not text:
        return moves
    try:
        wanted = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise PlanInputError(f"--moves must be indices I[,I...], got {text!r}") from None
    by_index = {mv.index: mv for mv in moves}
    missing = [i for i in wanted if i not in by_index]
    if missing:
        raise PlanInputError(f"--moves: the bag has no move {missing[0]} (moves 1 to {len(moves)})")
    return [by_index[i] for i in wanted]


def run(args: argparse.Namespace) -> int:
    from ..analysis.identify import identify, missing_joints, move_data
    from ..models import get_model
    from ..util.outputs import Outputs
    from ..analysis.report import find_moves
    from .common import overrides_for

    _checks(args)
    Outputs.precheck(args.out, args.plot)
    model = get_model(args.model)
    params = overrides_for(model, args.set)
    moves = _selected(find_moves(args.bag, args.merge), args.moves, args.bag)
    joint_names = [s.strip() for s in args.joint_names.split(",")] if args.joint_names else None
    if args.frequency:
        return _frequency(args, model, moves, params)
    names = _names(model, args.param)
    data = [move_data(model, mv, 5.0 if args.window is None else args.window, joint_names) for mv in moves]
    missing = missing_joints(model, data)
    if missing:
        print(f"note: /joint_states has no {', '.join(missing)}: fitted to the other joints only")
    result = identify(model, data, names, params, args.coverage)
    for e in result.estimates:
        print(f"{e.name} = {e.value:.8g} +- {e.stderr:.3g} (standard error); {e.coverage:.0%} interval "
              f"[{e.lo:.8g}, {e.hi:.8g}]")
    print(f"measurement delay {result.delay * 1e3:.2f} ms; residual RMS " +
          ", ".join(f"{k} {v:.3g}" for k, v in result.rms.items()) +
          f"; {result.samples} samples of {len(data)} moves, condition {result.condition:.3g}, "
          f"{result.seconds:.1f} s")
    files = Outputs()
    if args.out:
        import yaml

        head = (f"# identified by robust-planner identify from {args.bag} ({len(data)} moves); the interval is the "
                "suggested spec range (--spec-range LO:HI, or robust_parameters NAME=LO:HI)\n")
        files.text(args.out, head + yaml.safe_dump(result.fragment(), sort_keys=False))
    if args.plot:
        files.add(args.plot, lambda tmp: _plot(result, model, tmp))
    files.commit()
    return 0


def _plot(result: Any, model: Any, path: Any) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(result.fits), 1, figsize=(9, 2.6 * len(result.fits)), squeeze=False)
    for ax, (label, t, q, sim, joints) in zip(axes[:, 0], result.fits):
        for k, name in enumerate(joints):
            ax.plot(t, q[:, k], ".", ms=2, label=f"{name} measured")
            ax.plot(t, sim[:, k], "-", lw=1, label=f"{name} simulated")
        ax.set_title(label)
        ax.set_xlabel("t from the move's start (s)")
        ax.legend(fontsize=7)
    est = ", ".join(f"{e.name} = {e.value:.6g} [{e.lo:.6g}, {e.hi:.6g}]" for e in result.estimates)
    fig.suptitle(f"{model.name}: {est}")
    fig.tight_layout()
    fig.savefig(path, format="png")
    plt.close(fig)


def _frequency(args: argparse.Namespace, model: Any, moves: list, params: dict) -> int:
    from ..analysis.frequency import map_to_parameter, residual_modes

    name = _names(model, args.param)[0] if args.param else None
    if args.param and len(_names(model, args.param)) != 1:
        raise PlanInputError("--frequency maps the mode to one parameter: give one --param NAME")
    if args.window is not None and args.window <= 0:
        raise PlanInputError(f"--frequency needs free vibration to look at: --window must be > 0 s, got {args.window:g}")
    for mv in moves:
        for mode in residual_modes(mv, math.inf if args.window is None else args.window):
            if not math.isfinite(mode.frequency):
                print(f"move {mv.index} ({mv.plan_type}) {mode.joint}: {mode.method}")
                continue
            line = (f"move {mv.index} ({mv.plan_type}) {mode.joint}: {mode.frequency:.4f} Hz, damping ratio "
                    f"{mode.damping:.4f} ({mode.method})")
            if name is not None:
                value = map_to_parameter(model, mv, name, params, mode.frequency)
                line += f"; {name} = {value:.5g} for this frequency" if value is not None else \
                    f"; no value of {name} gives it"
            print(line)
    return 0
