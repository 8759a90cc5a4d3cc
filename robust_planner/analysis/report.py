"""Offline report of a recorded session: every move found in a bag, its residual vibration recomputed.

Reads the bag with no ROS graph (:class:`~robust_planner.bag.reader.BagReader`
and the CDR decoder). A *move* is a message on the planner's
``joint_trajectory`` topic; the plan type and model come from the
planner's ``/parameter_events`` (``robust_parameters``, ``model``), the
plant's true parameters and the move's start on the plant clock from the
plant's ``/diagnostics`` report (else from its ``/parameter_events``, and
the first ``/joint_states`` after the plan).

For each move, over the settle window ``[start + tf, start + tf + settle]``
of ``/joint_states`` (plant clock):

* ``peak_to_peak[j] = max q_j - min q_j`` for every joint;
* ``residual_energy``: the model's energy ``E(q, w)`` (eqs. 30-32,
  ``U = k (dq^2/2 + dq^4/4)``) with the plant's parameters, minus its value
  at the goal; the median over the window (E is conserved after ``tf``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..bag.reader import BagReader
from ..errors import BagError, PlannerError
from ..dynamics.metrics import residual_energy
from ..models import model_for_record
from ..dynamics.rest import rest_goal
from ..bag.keys import KEY_PLAN_ID, KEY_STARTED_AT, PLAN_ID_PREFIX, PLAN_STATUS, RESIDUAL_STATUS

__all__ = ["RecordedMove", "find_moves", "analyse", "format_table", "plot_move", "move_label", "MOTION_NOTE"]

MOTION_NOTE = "*: the plant was not at rest when the move started (still moving from the move before)"
"""The footnote of a table with a starred label (the demo's and the report's)."""


def move_label(robust_terms: str, from_rest: bool) -> str:
    """A move's label in the demo's table, the report's table and its plot: ``nominal`` or ``robust <terms>``,
    starred when the move did not start at rest (:data:`MOTION_NOTE`)."""
    return (f"robust {robust_terms}" if robust_terms else "nominal") + ("" if from_rest else "*")


@dataclass
class RecordedMove:
    """One planned move and what the plant did.

    Attributes
    ----------
    index : int
        1-based, in the order of the bag.
    plan_type : str
        ``nominal`` or ``robust <names>``.
    log_time : int
        When the plan was recorded (ns since the epoch).
    joint_names : list of str
        Joints of the trajectory (the actuated ones).
    t, positions, effort : ndarray
        Planned trajectory: times (s), shape (K,); positions, shape (K, n_act); effort, shape (K,) (one joint),
        (K, n_act) (several) or empty.
    planned : dict
        Full planned state (``planned_states``): ``{"t", "names", "positions"}`` or empty.
    measured : dict
        ``{"t", "names", "positions", "velocities", "effort"}`` of ``/joint_states`` from the start.
    start : float
        Start on the plant clock (s).
    params : dict of str to float
        Plant parameters.
    model : str
    plant_report : dict of str to str
        The plant's own ``/diagnostics`` values, if recorded.
    """

    index: int
    plan_type: str
    log_time: int
    joint_names: list[str]
    t: np.ndarray
    positions: np.ndarray
    effort: np.ndarray
    model: str = "flexible_joint"
    plan_id: str = ""
    planned: dict[str, Any] = field(default_factory=dict)
    measured: dict[str, Any] = field(default_factory=dict)
    start: float = math.nan
    params: dict[str, float] = field(default_factory=dict)
    plant_report: dict[str, str] = field(default_factory=dict)
    result: dict[str, Any] = field(default_factory=dict)
    velocities: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Planned velocities of the trajectory's joints, shape (K, n_act) (empty when the points carry none)."""
    plant_settings: dict[str, Any] = field(default_factory=dict)
    """The plant's parameters when the move was recorded (mode, kp, kd, ...), from ``/parameter_events``."""

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0


REST_SPEED = 1e-6
"""(joint units/s) The largest joint speed of a start at rest."""


def _stamp(h: dict[str, Any]) -> float:
    return h["stamp"]["sec"] + h["stamp"]["nanosec"] * 1e-9


def _dur(d: dict[str, Any]) -> float:
    return d["sec"] + d["nanosec"] * 1e-9


def _param_value(v: dict[str, Any]) -> Any:
    return {1: v["bool_value"], 2: v["integer_value"], 3: v["double_value"], 4: v["string_value"]}.get(v["type"])


def _topics(reader: BagReader) -> tuple[list[str], list[str], list[str], list[str]]:
    """``(trajectories, planned states, joint states, all wanted)`` topics of the bag; BagError without moves."""
    by_type: dict[str, list[str]] = {}
    for name, info in reader.topics.items():
        by_type.setdefault(info.type, []).append(name)
    trajs = [t for t in by_type.get("trajectory_msgs/msg/JointTrajectory", []) if t.endswith("joint_trajectory")]
    planned = [t for t in by_type.get("trajectory_msgs/msg/JointTrajectory", []) if t.endswith("planned_states")]
    states = [t for t in by_type.get("sensor_msgs/msg/JointState", []) if t.endswith("joint_states")]
    if not trajs:
        raise BagError(f"{reader.path}: no joint_trajectory topic in the bag, so no moves "
                       f"(topics: {', '.join(sorted(reader.topics))})")
    if not states:
        raise BagError(f"{reader.path}: no /joint_states in the bag: nothing measured")
    wanted = trajs[:1] + planned[:1] + states[:1] + [t for t in ("/diagnostics", "/parameter_events")
                                                     if t in reader.topics]
    return trajs, planned, states, wanted


def _recorded_move(d: dict[str, Any], log_time: int, index: int, planner: dict[str, Any], plant: dict[str, Any],
                   described: dict[str, dict[str, str]]) -> RecordedMove:
    """A recorded JointTrajectory (decoded ``d``) as a move, labelled by its plan's description."""
    pts = d["points"]
    t = np.array([_dur(p["time_from_start"]) for p in pts])
    pos = np.array([p["positions"] for p in pts], dtype=float)
    ncols = pos.shape[1] if pos.ndim == 2 else 1
    eff = np.array([p["effort"] if p["effort"] else [np.nan] * ncols for p in pts], dtype=float)
    eff = eff[:, 0] if eff.ndim == 2 and eff.shape[1] == 1 else eff  # one joint: (K,); several: (K, n_act)
    fid = str(d["header"]["frame_id"])
    pid = fid[len(PLAN_ID_PREFIX):] if fid.startswith(PLAN_ID_PREFIX) else ""
    desc = described.get(pid)
    if desc is not None:  # the plan says what it is: right even when the recorder started late
        rob, model = desc.get("robust_parameters", ""), desc.get("model", "flexible_joint")
    elif pid and "robust_parameters" not in planner:  # neither its description nor the planner's parameters
        rob, model = None, str(planner.get("model", "flexible_joint"))
    else:  # no description recorded (older bags, or it was lost): the planner's parameters at the time
        rob, model = str(planner.get("robust_parameters", "") or ""), str(planner.get("model", "flexible_joint"))
    label = "unknown plan" if rob is None else move_label(rob, True)
    mv = RecordedMove(index, label, log_time, list(d["joint_names"]), t, pos,
                      eff if np.isfinite(eff).all() else np.zeros(0), model, pid)
    mv.params = {k.split(".", 1)[1]: float(v) for k, v in plant.items() if k.startswith("model_parameters.")}
    if pts and all(len(p["velocities"]) == pos.shape[1] for p in pts):
        mv.velocities = np.array([p["velocities"] for p in pts], dtype=float)
    mv.plant_settings = {k: v for k, v in plant.items() if not k.startswith("model_parameters.")}
    return mv


BEFORE_START = 0.5
"""(s) Joint states kept from before a move's start (its starting state)."""


def _attach(moves: list[RecordedMove], reports: list[dict[str, str]], js: list[tuple]) -> None:
    """Give each move its plant report (by plan id) and the joint states measured until the next move.

    With the plant's reports, a move's samples are chosen on the plant clock (their stamps, from
    :data:`BEFORE_START` before its ``started_at`` to the next move's): the order in which a loaded recorder
    took the trajectory and the samples does not matter. Without them, by log time, from the trajectory on.
    """
    log_times = np.array([j[0] for j in js])
    stamps = np.array([j[1] for j in js])
    by_id = {r[KEY_PLAN_ID]: r for r in reports if r.get(KEY_PLAN_ID)}
    for i, mv in enumerate(moves):
        # pair by plan id; only bags without ids fall back to the order of arrival
        report = by_id.get(mv.plan_id) if mv.plan_id else (reports[i] if i < len(reports) and not by_id else None)
        if report is not None:
            mv.plant_report = report
            mv.params.update({k.split(".", 1)[1]: float(v) for k, v in report.items()
                              if k.startswith("model_parameters.")})
    starts = [float(mv.plant_report[KEY_STARTED_AT]) if mv.plant_report.get(KEY_STARTED_AT) else None
              for mv in moves]
    for i, mv in enumerate(moves):
        start = starts[i]
        if start is not None:
            nxt = next((s for s in starts[i + 1:] if s is not None), math.inf)
            sel = (stamps >= start - BEFORE_START) & (stamps < nxt)
        else:
            end = moves[i + 1].log_time if i + 1 < len(moves) else None
            sel = (log_times >= mv.log_time) & ((log_times < end) if end is not None else True)
        rows = [js[k] for k in np.flatnonzero(sel)]
        if not rows:
            continue
        names = rows[0][2]
        mv.measured = {"t": np.array([r[1] for r in rows]), "names": names,
                       "positions": np.array([r[3] for r in rows], dtype=float),
                       "velocities": np.array([r[4] for r in rows], dtype=float),
                       "effort": np.array([r[5] if r[5] else [0.0] * len(names) for r in rows], dtype=float)}
        started = mv.plant_report.get(KEY_STARTED_AT)
        mv.start = float(started) if started else float(mv.measured["t"][0])
        # the last sample before the move began (the plant's state when it started), else the first one
        before = int(np.searchsorted(mv.measured["t"], mv.start + 1e-9)) - 1
        v0 = mv.measured["velocities"][max(before, 0)]
        # a measured speed within six sigmas of the plant's velocity noise is rest
        noise = {**mv.plant_settings, **mv.plant_report}.get("velocity_noise", 0.0)
        rest_speed = max(REST_SPEED, 6 * float(noise or 0.0))
        if np.max(np.abs(v0)) > rest_speed and mv.plan_type != "unknown plan":
            mv.plan_type += "*"


def find_moves(bag: str | Path, merge: bool = False) -> list[RecordedMove]:
    """Every move in ``bag`` with its plan, measurements and plant data (see the module doc); ``merge``
    reads every file of the folder, also those its metadata.yaml does not list."""
    reader = BagReader(bag, merge)
    reader.check()  # a corrupt chunk is named, not read as altered data
    trajs, planned, states, wanted = _topics(reader)
    planner: dict[str, Any] = {}
    plant: dict[str, Any] = {}
    moves: list[RecordedMove] = []
    js: list[tuple[int, float, list[str], list[float], list[float], list[float]]] = []
    reports: list[dict[str, str]] = []
    described: dict[str, dict[str, str]] = {}  # the planner's own description of each plan, by id
    pending: tuple[int, dict[str, Any]] | None = None
    for m in reader.messages(wanted):
        d = m.decode()
        if m.topic == "/parameter_events":
            target = planner if d["node"].endswith("planner_node") else plant if d["node"].endswith("plant_node") \
                else None
            if target is not None:
                for p in d["new_parameters"] + d["changed_parameters"]:
                    target[p["name"]] = _param_value(p["value"])
        elif m.topic == "/diagnostics":
            for st in d["status"]:
                values = {kv["key"]: kv["value"] for kv in st["values"]}
                if st["name"] == RESIDUAL_STATUS:
                    reports.append(values)
                elif st["name"] == PLAN_STATUS and values.get(KEY_PLAN_ID):
                    described[values[KEY_PLAN_ID]] = values
        elif m.topic in trajs:
            moves.append(_recorded_move(d, m.log_time, len(moves) + 1, planner, plant, described))
            if pending is not None and abs(m.log_time - pending[0]) < 1e9:  # published together
                moves[-1].planned, pending = pending[1], None
        elif m.topic in planned:
            pts = d["points"]
            pending = (m.log_time, {"t": np.array([_dur(p["time_from_start"]) for p in pts]),
                                    "names": list(d["joint_names"]),
                                    "positions": np.array([p["positions"] for p in pts], dtype=float)})
            if moves and not moves[-1].planned and abs(m.log_time - moves[-1].log_time) < 1e9:
                moves[-1].planned, pending = pending[1], None
        elif m.topic in states:
            js.append((m.log_time, _stamp(d["header"]), d["name"], d["position"], d["velocity"], d["effort"]))
    _attach(moves, reports, js)
    return moves


def analyse(moves: list[RecordedMove], settle: float = 10.0, model_file: str | None = None) -> list[RecordedMove]:
    """Fill ``move.result``: peak effort, peak-to-peak per joint and residual energy."""
    for mv in moves:
        res: dict[str, Any] = {"plan": mv.plan_type, "duration": mv.duration}
        meas = mv.measured
        if not meas:
            res["error"] = "no /joint_states during the move"
            mv.result = res
            continue
        t = meas["t"]
        win = (t >= mv.start + mv.duration) & (t <= mv.start + mv.duration + settle)
        during = (t >= mv.start) & (t <= mv.start + mv.duration)
        res["peak_effort"] = float(np.max(np.abs(mv.effort))) if mv.effort.size else (
            float(np.max(np.abs(meas["effort"][during]))) if during.any() else math.nan)
        res["window_s"] = float(t[win][-1] - t[win][0]) if win.sum() > 1 else 0.0
        res["peak_to_peak"] = {n: float(np.ptp(meas["positions"][win, k])) if win.any() else math.nan
                               for k, n in enumerate(meas["names"])}
        res["residual_energy"] = _energy(mv, win, model_file)
        if mv.plant_report:
            res["plant_reported"] = {k: mv.plant_report[k] for k in mv.plant_report
                                     if k == "residual_energy" or k.startswith("peak_to_peak")}
        mv.result = res
    return moves


def _energy(mv: RecordedMove, win: np.ndarray, model_file: str | None = None) -> float:
    """Median over the window of ``E(x) - E(goal)`` with the plant's parameters."""
    try:
        model = model_for_record(mv.model, None, model_file)  # a bag never makes us import a .py file
    except PlannerError:
        return math.nan
    if not win.any() or len(mv.measured["names"]) != len(model.joints):
        return math.nan
    params = model.parameter_values({k: v for k, v in mv.params.items() if k in model.param_names})
    x = np.zeros((model.n, int(win.sum())))
    names = mv.measured["names"]
    act_goal = dict(zip(mv.joint_names, mv.positions[-1]))
    for j in model.joints:
        k = names.index(j.name) if j.name in names else model.joints.index(j)
        x[model.state_index(j.position)] = mv.measured["positions"][win, k]
        x[model.state_index(j.velocity)] = mv.measured["velocities"][win, k]
    goal = rest_goal(model, [act_goal.get(j.name, mv.positions[-1][i]) for i, j in enumerate(model.actuated_joints)],
                     params)
    return float(np.median(residual_energy(model, x, goal, params)))


def format_table(moves: list[RecordedMove]) -> str:
    """One row per move: plan type, duration, peak effort, p2p residual per joint, residual energy."""
    joints = sorted({n for mv in moves for n in mv.result.get("peak_to_peak", {})},
                    key=lambda n: [n for mv in moves for n in mv.measured.get("names", [])].index(n))
    head = f"{'move':>4}  {'plan':<14} {'tf (s)':>7} {'peak |u|':>9} " + " ".join(
        f"{'p2p ' + n + ' (rad)':>17}" for n in joints) + f" {'energy (J)':>11}"
    lines = [head, "-" * len(head)]
    starred = any(mv.plan_type.endswith("*") for mv in moves)
    for mv in moves:
        r = mv.result
        if "error" in r:
            lines.append(f"{mv.index:>4}  {mv.plan_type:<14} {mv.duration:>7.3f}  {r['error']}")
            continue
        lines.append(f"{mv.index:>4}  {mv.plan_type:<14} {mv.duration:>7.3f} {r['peak_effort']:>9.4f} " + " ".join(
            f"{r['peak_to_peak'].get(n, math.nan):>17.5f}" for n in joints) + f" {r['residual_energy']:>11.3e}")
    return "\n".join(lines + ([MOTION_NOTE] if starred else []))


def plot_move(mv: RecordedMove, path: str | Path, settle: float = 10.0) -> None:
    """Planned against measured positions, effort, and the residual window of one move.

    The time axis runs from the move's start to the end of its settle window (``tf + settle``): what the
    plant did later (the next move's reset) is not shown. Quantities carry the model's units.
    """
    from .plotting import _plt, _save, effort_label, joint_unit, position_unit

    plt = _plt()
    meas = mv.measured
    names = list(meas["names"])
    try:
        model = model_for_record(mv.model, None, None)  # units and labels only; never imports a file
        # the measured joints' units, by their names on the wire (in the model's joint order)
        by_index = {n: joint_unit(model, j) for n, j in zip(names, model.joints)}
        unit, effort = position_unit(model), effort_label(model)
    except PlannerError:
        by_index, unit, effort = {}, "rad", "effort"
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    t_all = meas["t"] - mv.start
    shown = (t_all >= -0.05) & (t_all <= mv.duration + settle)
    t = t_all[shown]
    for k, n in enumerate(names):
        ax1.plot(t, meas["positions"][shown, k], label=f"{n} measured [{by_index.get(n, unit)}]", color=f"C{k}")
    planned = mv.planned or {"t": mv.t, "names": mv.joint_names, "positions": mv.positions}
    for k, n in enumerate(planned["names"]):
        ax1.plot(planned["t"], planned["positions"][:, k], "--", color=f"C{names.index(n) if n in names else k}",
                 label=f"{n} planned")
    mode = mv.plant_report.get("mode", "")
    ax1.set_ylabel(f"position [{unit}]")
    ax1.set_title(f"move {mv.index}: {mv.plan_type}, tf = {mv.duration:.3f} s" + (f", {mode} mode" if mode else "")
                  + ", plant " + ", ".join(f"{k} = {v:g}" for k, v in mv.params.items()))
    act = [names.index(n) for n in mv.joint_names if n in names]
    if act:
        ax2.plot(t, meas["effort"][shown, act[0]], label=f"{mv.joint_names[0]} measured", color="C3")
    if mv.effort.size:
        ax2.plot(mv.t, mv.effort, "--", label="planned", color="k", lw=0.8)
    ax2.set_ylabel(effort)
    win = (t >= mv.duration) & (t <= mv.duration + settle)
    goal = dict(zip(mv.joint_names, mv.positions[-1]))
    g = next(iter(goal.values()))
    for k, n in enumerate(names):
        ax3.plot(t[win], meas["positions"][shown][win, k] - goal.get(n, g), label=n, color=f"C{k}")
    ax3.set_ylabel(f"residual q - q_goal [{unit}]")
    ax3.set_xlabel("t since the move started [s]")
    for ax in (ax1, ax2, ax3):
        ax.axvline(mv.duration, color="0.5", lw=0.8, ls=":", label=f"tf = {mv.duration:.3f} s")
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
