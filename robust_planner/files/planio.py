"""Plan and evaluation files: PLAN.json, EVAL.json and the CSV position profile.

Every file is written atomically through :class:`robust_planner.util.outputs.Outputs`
(temporary files beside the targets, then ``os.replace``), so a failed or
interrupted write never leaves a half file.
"""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..util.inputs import read_text
from ..util.text import short
from ..errors import ModelError, PlanFileError
from ..models import model_for_record
from ..util.outputs import clean_json
from ..dynamics.profile import Profile, Samples, jumps, knot_input, sample
from ..methods.request import MAX_DURATION
from ..methods.result import Plan

__all__ = ["plan_to_dict", "read_plan", "csv_text", "profile_csv", "profile_from_dict"]

PLAN_FORMAT = "robust_planner.plan/1"
MAX_PLAN_POINTS = 10_000_001
"""Most points a PLAN.json may hold (a plan is written on a 1 ms grid: MAX_DURATION s)."""


def plan_to_dict(res: Plan, period: float = 1e-3) -> dict[str, Any]:
    """PLAN.json content. Arrays are on a uniform grid of step <= ``period`` s."""
    model = res.model
    d: dict[str, Any] = {
        "format": PLAN_FORMAT,
        "model": model.name,
        "model_source": model.source.to_dict() if model.source is not None else None,
        "parameters": res.parameters,
        "robust_parameters": list(res.robust_terms),
        "duration": res.duration,
        "effort_limit": res.effort_limit,
        "nu": res.nu,
        "success": res.success,
        "status": res.status,
        "message": res.message,
        "cost": clean_json(res.cost),
        "peak_effort": clean_json(res.peak_effort),
        "solve_time_s": res.solve_time_s,
        "time_split_s": dict(res.timings),
        "mesh_size": res.mesh_size,
        "max_bc_residual": clean_json(res.max_bc_residual),
        "max_rms_residual": clean_json(res.max_rms_residual),
        "goal_error": clean_json(res.goal_error),
        "unseen_goal_error": clean_json(res.unseen_goal_error),
        "worst_energy": clean_json(res.worst_energy),
        "worst_at": dict(res.worst_at),
        "joint_limits": res.limits.to_dict() if res.limits is not None else {},
        "limit_use": [u.to_dict() for u in res.limit_use],
        "start": res.start.tolist(),
        "goal": res.goal.tolist(),
        "state_names": list(model.state_names),
        "state_units": list(model.state_units),
        "input_names": list(model.input_names),
        "input_units": list(model.input_units),
        "effort_input": model.effort_input,
        "joints": [{"name": j.name, "position": j.position, "velocity": j.velocity, "actuated": j.actuated}
                   for j in model.joints],
        "dropped_conditions": [
            {"condition": f"{c.name}(tf) = 0" if c.index >= model.n else f"{c.name}(tf) = goal",
             "kind": c.kind, "reason": c.reason, "achieved": c.fixed_value}
            for c in (res.conditions.dropped if res.conditions else [])
        ],
        "continuation_nu": res.continuation,
        "warnings": list(res.warnings),
        "robustness_not_imposed": list(res.not_imposed),
        "t": [],
        "states": [],
        "inputs": [],
    }
    if res.success:
        prof = res.profile(period)
        d["t"] = prof.t.tolist()
        d["states"] = prof.states.tolist()
        d["inputs"] = prof.inputs.tolist()
        if res.trajectory is not None:  # a direct plan's input exactly: piecewise linear, a knot twice = a jump
            d["input_knots"] = {"t": res.trajectory.knots.tolist(), "u": res.trajectory.u.tolist()}
    return d


def read_plan(path: str | Path, model_file: str | None = None) -> Profile:
    """Load PLAN.json as a :class:`Profile`; clear errors for missing or bad files.

    A plan made with a built-in model loads it; one made with a user's model file loads it
    only when ``model_file`` names it (and its content hash matches the plan's record).
    """
    path = Path(path)
    text = read_text(path, "plan", PlanFileError)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}: not a plan file (invalid JSON at line {exc.lineno})") from None
    return profile_from_dict(data, str(path), model_file)


def profile_from_dict(data: Any, where: str = "<plan>", model_file: str | None = None) -> Profile:
    if not isinstance(data, dict) or data.get("format") != PLAN_FORMAT:
        raise PlanFileError(f"{where}: not a robust_planner plan (missing format {PLAN_FORMAT!r})")
    if not data.get("success"):
        raise PlanFileError(f"{where}: the plan failed ({data.get('message', 'no message')}); nothing to evaluate")
    try:
        model = model_for_record(data.get("model"), data.get("model_source"), model_file)
        t = np.asarray(data["t"], dtype=float)
        states = np.asarray(data["states"], dtype=float)
        inputs = np.asarray(data["inputs"], dtype=float)
        knots = _input_knots(data.get("input_knots"), where, float(data["duration"]), len(model.inputs))
        prof = Profile(model, {k: float(v) for k, v in data["parameters"].items()},
                       np.asarray(data["start"], float), np.asarray(data["goal"], float),
                       float(data["duration"]), t, states, inputs,
                       input_fn=knot_input(*knots) if knots is not None else None,
                       breakpoints=jumps(knots[0]) if knots is not None else ())
    except ModelError as exc:
        raise PlanFileError(f"{where}: {exc}") from None
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise PlanFileError(f"{where}: malformed plan file ({type(exc).__name__}: {short(str(exc))})") from None
    if not (0 < prof.duration <= MAX_DURATION) or t.size > MAX_PLAN_POINTS:
        raise PlanFileError(f"{where}: a plan of {prof.duration:g} s and {t.size} points is beyond the caps "
                            f"(MAX_DURATION {MAX_DURATION:g} s, {MAX_PLAN_POINTS} points)")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(states)) and np.all(np.isfinite(inputs))):
        raise PlanFileError(f"{where}: the plan's arrays hold non-finite values")
    if states.shape != (t.size, model.n) or inputs.shape != (t.size, len(model.inputs)):
        raise PlanFileError(f"{where}: arrays have inconsistent shapes {states.shape}, {inputs.shape}")
    return prof


def _input_knots(raw: Any, where: str, duration: float, n_u: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``input_knots`` of a plan file checked: ``t`` non-decreasing from 0 to the duration, ``u`` (K, n_u)."""
    if raw is None:
        return None
    if not isinstance(raw, dict) or not isinstance(raw.get("t"), list) or not isinstance(raw.get("u"), list):
        raise PlanFileError(f"{where}: input_knots must be {{\"t\": [...], \"u\": [[...], ...]}}")
    if len(raw["t"]) > MAX_PLAN_POINTS:
        raise PlanFileError(f"{where}: input_knots hold {len(raw['t'])} knots, at most {MAX_PLAN_POINTS}")
    t, u = np.asarray(raw["t"], dtype=float), np.asarray(raw["u"], dtype=float)
    if t.ndim != 1 or t.size < 2 or u.shape != (t.size, n_u):
        raise PlanFileError(f"{where}: input_knots must be K >= 2 times and K x {n_u} inputs, got shapes "
                            f"{t.shape} and {u.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
        raise PlanFileError(f"{where}: input_knots hold non-finite values")
    if np.any(np.diff(t) < 0) or t[0] != 0.0 or abs(t[-1] - duration) > 1e-9 * max(1.0, duration):
        raise PlanFileError(f"{where}: input_knots times must rise from 0 to the duration {duration:g} s, got "
                            f"{t[0]:g} .. {t[-1]:g}" + (" (not non-decreasing)" if np.any(np.diff(t) < 0) else ""))
    return t, u


def profile_csv(profile: Profile, period: float, joint_names: list[str]) -> str:
    """The CSV table of a planned profile: the samples a JointTrajectory carries (one rule for both).

    Rows every ``period`` s before ``tf``, a row at ``tf`` with the plan's end values (the effort ``u(tf-)``
    just before the end) and the rest row :data:`~robust_planner.dynamics.profile.END_STEP` later (goal,
    velocity 0, the holding effort): a drive that interpolates the effort linearly gives the whole input up
    to ``tf`` and holds the goal after it, so the move ends at rest; one that holds each row holds ``u(tf-)``
    for 1 us more (:func:`~robust_planner.dynamics.profile.sample` with ``exact_end``).
    """
    model = profile.model
    return csv_text(sample(profile, period, list(joint_names), exact_end=True),
                    actuated=[j.actuated for j in model.joints])


def csv_text(samples: Samples, actuated_only: bool = True, actuated: list[bool] | None = None) -> str:
    """CSV position profile: ``t`` then position, velocity, acceleration, effort per joint.

    Only the actuated joints are written (``actuated`` marks them).
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = [i for i, a in enumerate(actuated or [True] * len(samples.joint_names)) if a or not actuated_only]
    header = ["t"]
    for i in cols:
        n = samples.joint_names[i]
        header += [f"{n}_position", f"{n}_velocity", f"{n}_acceleration", f"{n}_effort"]
    w.writerow(header)
    for k, tk in enumerate(samples.t):
        row = [f"{tk:.9f}"]
        for i in cols:
            row += [repr(float(samples.positions[k, i])), repr(float(samples.velocities[k, i])),
                    repr(float(samples.accelerations[k, i])), repr(float(samples.joint_efforts[k, i]))]
        w.writerow(row)
    return buf.getvalue()
