"""The nodes' parameters: one table per node, the single source of their schema.

Each :class:`Param` gives a parameter's name, type, default, range (or choices), unit, one line of doc,
and whether it is read-only. :data:`PLANNER`, :data:`PLANT` and :data:`RECORDER` generate:

* each node's declarations and descriptors (:func:`robust_planner.ros.common.declare_table`);
* the type and range checks of a set, in the node's ``on_set`` callback (:func:`check_value`), and of the
  planner's configuration (:func:`check`, used by :mod:`robust_planner.files.config`);
* the value parsing of ``robust-planner call --set NAME=VALUE`` (:func:`parse_text`);
* the parameter tables of ``msg_docs/{planner,plant,recorder}_node.md`` (:func:`markdown_table`; a test fails
  when a document and its table differ: ``python -m robust_planner.files.parameters NODE`` prints the table).

A ``double`` accepts an integer (ROS users type ``2`` for 2.0): the value is checked as a number.

This is the small equivalent of ros2_controllers' generate_parameter_library (not on PyPI).
Checks that need the model (joint counts, rest states, robustness terms, model parameter domains)
stay in :mod:`robust_planner.files.config`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError

__all__ = ["Param", "PLANNER", "PLANNER_BY_NAME", "PLANT", "RECORDER", "TABLES", "CONFIG_KEYS", "NODE_KEYS",
           "check", "check_value", "parse_text", "markdown_table", "node_table", "DEFAULT_TOPICS", "DEFAULT_BAG"]


@dataclass(frozen=True)
class Param:
    """One parameter.

    Attributes
    ----------
    name : str
    type : {"double", "integer", "bool", "string", "double[]", "string[]", "double or string"}
    default : Any
        Default value (for ``joint_names``, the node puts in the model's joint names).
    lo, hi : float or None
        Inclusive range of a number (``double``, ``integer``), None when unbounded.
    unit : str
    doc : str
        One line.
    choices : tuple of str
        The accepted values of a string (empty: any text).
    read_only : bool
    node_only : bool
        A node setting (queue, budgets), not part of a planning configuration file.
    range_text : str
        The range column of the docs when it is not ``lo``/``hi``/``choices``.
    """

    name: str
    type: str
    default: Any
    doc: str
    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    choices: tuple[str, ...] = ()
    read_only: bool = False
    node_only: bool = False
    range_text: str = ""

    def range_doc(self) -> str:
        if self.range_text:
            return self.range_text
        if self.choices:
            return " or ".join(f"`{c}`" for c in self.choices)
        if self.lo is not None or self.hi is not None:
            return f"[{_num(self.lo)}, {_num(self.hi)}]"
        return ""


def _num(v: float | None) -> str:
    if v is None:
        return "∞"
    return f"{int(v)}" if float(v).is_integer() and abs(v) < 1e7 else f"{v:g}"


#: (s) Shortest output sample period.
MIN_SAMPLE_PERIOD = 1e-5

PLANNER: tuple[Param, ...] = (
    Param("model", "string", "flexible_joint", "plant model: built-in name, module or `.py` file (a relative path "
          "is relative to the `--params-file` that sets it)", read_only=True,
          range_text="built-in name, module or `.py` file"),
    Param("joint_names", "string[]", [], "joint names, in the model's joint order (default: the model's)",
          read_only=True, range_text="one per model joint, distinct"),
    Param("start_positions", "double[]", [0.0], "start of `~/plan` with `start_from: parameter` (at rest)",
          unit="rad (m)", range_text="finite; 1 entry (all joints), one per actuated joint (the others where the "
          "model rests: a spring deflected by gravity) or one per joint"),
    Param("goal_positions", "double[]", [0.0], "goal of `~/plan` (at rest); one entry for all joints only when "
          "they share a unit", unit="rad (m)",
          range_text="as above, and a rest state of the model held within `effort_limit`"),
    Param("duration", "double or string", "2.0", "move duration tf; `auto` = shortest feasible (needs "
          "`effort_limit`): the minimum time, a bang-bang effort that steps at its switches", unit="s",
          range_text="number > 0 (at most 10000), or `auto`"),
    Param("robust_parameters", "string", "", "comma-separated robustness terms: `NAME` (first order, S(tf) = 0), "
          "`NAME^2` (second order too), `NAME@VALUE` (a plant copy with NAME = VALUE brought to rest), "
          "`NAME=LO:HI` (the worst case over the range, minimax; two make a box; add `exact` for an exact "
          "nominal plant; needs `effort_limit`); empty = nominal plan", range_text="terms of the model's parameters"),
    Param("effort_limit", "double", 0.0, "limit on the magnitude of every effort input; 0 = none (an actuated "
          "joint's `max_effort` in the joint limits bounds its own input, and this tightens it)", lo=0.0, hi=1e9,
          unit="effort (N m)"),
    Param("joint_limits_file", "string", "", "ros2_control `joint_limits.yaml` (`joint_limits: {JOINT: "
          "{has_velocity_limits: true, max_velocity: ...}}`): limits every plan meets, as constraints (a relative "
          "path is relative to the `--params-file`); empty = none", read_only=True,
          range_text="a readable YAML file, or empty"),
    Param("smoothing_nu", "double", 1e-9, "smoothing of the effort saturation (paper eq. 29)", lo=1e-12, hi=1.0),
    Param("sample_period", "double", 0.004, "JointTrajectory point spacing", lo=MIN_SAMPLE_PERIOD, hi=1.0, unit="s"),
    Param("publish_effort", "bool", False, "fill JointTrajectoryPoint.effort: only for a controller with an "
          "effort command interface (a position-interface JTC rejects trajectories with effort)"),
    Param("start_from", "string", "measured", "start of `~/plan`: the latest `joint_states_topic` sample "
          "(positions and velocities), or `start_positions` at rest", choices=("measured", "parameter")),
    Param("joint_states_topic", "string", "/joint_states", "the measured joint states (sensor_msgs/JointState)",
          read_only=True, range_text="absolute topic name"),
    Param("max_state_age", "double", 0.5, "oldest measurement a plan may start from (receive time); with an "
          "older one a plan waits as long again for a fresh one, then is refused",
          lo=0.001, hi=60.0, unit="s"),
    Param("start_delay", "double", 0.0, "plan for a start this long after the measurement: the state is "
          "predicted forward on the model and `header.stamp` = measurement stamp + delay; 0 = start on receipt",
          lo=0.0, hi=60.0, unit="s"),
    Param("queue_depth", "integer", 16, "requests that may wait behind the one being solved (first come, first "
          "served): `queue_depth` + 1 are accepted at once, the next is rejected at once as `busy: ...`", lo=1,
          hi=10000, node_only=True),
    Param("solve_timeout", "double", 300.0, "time budget of one solve: a solve still running then is stopped "
          "and the request fails", lo=0.1, hi=86400.0, unit="s", node_only=True),
    Param("solve_memory_limit", "integer", 4096, "memory budget of the solve process (address space): a solve "
          "that needs more fails; a change applies from the next solve", lo=512, hi=2**20, unit="MiB",
          node_only=True),
    Param("library", "string", "", "a motion library folder (`robust-planner library`): a request that matches "
          "one of its entries is answered from it, any other is planned online; \"\" = none", read_only=True,
          node_only=True),
    Param("library_tolerance", "double", 1e-3, "how far a request's start state and goal may be from a library "
          "entry's, per joint (positions, and start velocities per s)", lo=0.0, hi=1.0, unit="joint units",
          node_only=True),
)

#: Default bag folder pattern of the recorder (time.strftime).
DEFAULT_BAG = "bags/robust_planner_%Y%m%d_%H%M%S"
#: Topics the recorder records by default.
DEFAULT_TOPICS = ["/joint_states", "/planner_node/joint_trajectory", "/planner_node/planned_states",
                  "/diagnostics", "/parameter_events", "/clock"]

PLANT: tuple[Param, ...] = (
    Param("model", "string", "flexible_joint", "plant model: built-in name, module or `.py` file (a relative path "
          "is relative to the `--params-file` that sets it)", read_only=True,
          range_text="built-in name, module or `.py` file"),
    Param("joint_names", "string[]", [], "names in `/joint_states`, in the model's joint order (default: the "
          "model's)", read_only=True, range_text="one per model joint, distinct"),
    Param("start_positions", "double[]", [0.1], "initial rest state, and the state of `~/reset`", unit="rad (m)",
          read_only=True, range_text="finite; 1 entry (all joints) or one per joint"),
    Param("mode", "string", "position", "execution: `position` (the motor follows the trajectory's positions "
          "through the kp/kd loop, plus its effort when given: what the planner's default, positions only, "
          "commands) or `torque` (effort open loop: needs effort in the trajectory)",
          choices=("position", "torque")),
    Param("kp", "double", 400.0, "position loop gain", lo=0.0, hi=1e7, unit="N m/rad"),
    Param("kd", "double", 40.0, "position loop damping", lo=0.0, hi=1e6, unit="N m s/rad"),
    Param("max_effort", "double", 1e6, "largest `|effort|` a trajectory may command; beyond it the trajectory "
          "is rejected", lo=0.0, hi=1e9, unit="effort (N m)"),
    Param("integration_rate", "double", 1000.0, "RK4 integration rate", lo=1000.0, hi=1e6, unit="Hz",
          read_only=True),
    Param("publish_rate", "double", 100.0, "`/joint_states` rate, on an absolute schedule in plant time "
          "(sample k at k / rate)", lo=1.0, hi=1000.0, unit="Hz"),
    Param("max_real_time_factor", "double", 0.0, "with `use_sim_time`, how much faster than real time a move "
          "may run (0 = as fast as the CPU allows); a recorder on sim time keeps up when this is moderate",
          lo=0.0, hi=1000.0),
    Param("settle_time", "double", 10.0, "window after a move for the residual vibration", lo=0.01, hi=600.0,
          unit="s"),
    Param("encoder_counts", "integer", 0, "encoder counts per revolution (per metre for a linear joint): "
          "`/joint_states` positions are quantised to them; 0 = exact", lo=0, hi=2**31 - 1, read_only=True),
    Param("position_noise", "double", 0.0, "standard deviation of the Gaussian noise on the published positions",
          lo=0.0, hi=1e3, unit="rad (m)", read_only=True),
    Param("velocity_noise", "double", 0.0, "standard deviation of the Gaussian noise on the published velocities",
          lo=0.0, hi=1e3, unit="rad/s (m/s)", read_only=True),
    Param("measurement_delay", "double", 0.0, "the published state is the plant's this long ago", lo=0.0, hi=1.0,
          unit="s", read_only=True),
    Param("seed", "integer", 0, "seed of the measurement noise (reproducible runs)", lo=0, hi=2**31 - 1,
          read_only=True),
    Param("joint_damping", "double", 0.0, "viscous damping the model lacks: every joint's acceleration gets "
          "`-joint_damping * velocity`", lo=0.0, hi=1e4, unit="1/s", read_only=True),
)

RECORDER: tuple[Param, ...] = (
    Param("output", "string", "", f"bag folder to write; empty = `{DEFAULT_BAG}`", read_only=True,
          range_text="a folder that does not exist (or `overwrite`)"),
    Param("topics", "string[]", DEFAULT_TOPICS, "topics to record, subscribed as their publishers appear",
          read_only=True, range_text="absolute topic names"),
    Param("overwrite", "bool", False, "replace an existing bag at `output`", read_only=True),
    Param("max_bag_size", "integer", 0, "split to a new `.mcap` file after this many bytes; 0 = never",
          lo=0, hi=2**62, unit="B", read_only=True),
    Param("max_bag_duration", "double", 0.0, "split to a new `.mcap` file after this long; 0 = never",
          lo=0.0, hi=1e7, unit="s", read_only=True),
    Param("chunk_size", "integer", 256 * 1024, "bytes of messages per zstd chunk: memory held, and what a SIGKILL "
          "can lose", lo=1024, hi=64 * 2**20, unit="B", read_only=True),
    Param("flush_period", "double", 0.5, "write the open chunk once it is this old: the most a SIGKILL can "
          "lose; 0 = by size only", lo=0.0, hi=3600.0, unit="s", read_only=True),
    Param("discovery_period", "double", 0.1, "how often to look for publishers of topics not yet subscribed",
          lo=0.01, hi=10.0, unit="s", read_only=True),
)

#: node name -> its table
TABLES: dict[str, tuple[Param, ...]] = {"planner_node": PLANNER, "plant_node": PLANT, "recorder_node": RECORDER}

PLANNER_BY_NAME: dict[str, Param] = {p.name: p for p in PLANNER}
CONFIG_KEYS: frozenset[str] = frozenset({"model_parameters", "joint_limits", "identified"} |
                                        {p.name for p in PLANNER if not p.node_only})
"""Keys of a planning configuration (``ros__parameters``); ``model_parameters`` and ``joint_limits`` (ros2_control's
format, :mod:`robust_planner.methods.limits`) are mappings; ``identified`` (written by ``robust-planner identify``) is
a record of where the model parameters came from, read and not used."""
NODE_KEYS: frozenset[str] = frozenset(p.name for p in PLANNER if p.node_only)


def check(name: str, value: Any, where: str = "") -> Any:
    """``value`` checked against the planner table's type and range of ``name`` (see :func:`check_value`)."""
    return check_value(PLANNER_BY_NAME[name], value, where)


def check_value(p: Param, value: Any, where: str = "") -> Any:
    """``value`` checked against ``p``'s type and range; :class:`ConfigError` says what came and what was expected.

    Numbers are returned as float (``double``) or int (``integer``); an integer is a valid ``double``.
    ``double[]`` entries must be finite numbers, ``string[]`` entries text. The planner's
    ``double or string`` (duration) and the model-dependent checks stay in :mod:`robust_planner.files.config`.
    """
    label = where or p.name
    if p.type in ("double[]", "string[]"):
        want = str if p.type == "string[]" else (int, float)
        if not isinstance(value, (list, tuple)) or any(isinstance(x, bool) or not isinstance(x, want) for x in value):
            raise ConfigError(f"{label} must be a list of {'names' if want is str else 'numbers'}, got {_short(value)}")
        if want is not str and not all(math.isfinite(x) for x in value):
            raise ConfigError(f"{label} must be finite, got {_short(value)}")
        return [float(x) for x in value] if want is not str else list(value)
    if p.type == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{label} must be true or false, got {_short(value)}")
        return value
    if p.type == "string":
        if not isinstance(value, str):
            raise ConfigError(f"{label} must be text, got {_short(value)}")
        if p.choices and value not in p.choices:
            raise ConfigError(f"{label} must be " + " or ".join(repr(c) for c in p.choices) + f", got {_short(value)}")
        return value
    if p.type in ("double", "integer"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{label} must be a number, got {_short(value)}")
        if p.type == "integer" and not float(value).is_integer():
            raise ConfigError(f"{label} must be a whole number, got {value!r}")
        v = float(value)
        lo = -math.inf if p.lo is None else p.lo
        hi = math.inf if p.hi is None else p.hi
        if not (math.isfinite(v) and lo <= v <= hi):
            unit = f" {p.unit}" if p.unit and " " not in p.unit else ""
            raise ConfigError(f"{label} must be in {p.range_doc()}{unit}, got {value!r}")
        return int(v) if p.type == "integer" else v
    return value


def parse_text(name: str, text: str) -> Any:
    """A command-line ``NAME=VALUE`` value typed by the table (``model_parameters.X``: a number).

    Raises ValueError with the expected type when the text does not parse as it.
    """
    p = PLANNER_BY_NAME.get(name)
    kind = "double" if p is None and name.startswith("model_parameters.") else (p.type if p else None)
    t = text.strip()
    if kind in ("double", "integer"):
        try:
            return int(t) if kind == "integer" else float(t)
        except ValueError:
            raise ValueError(f"{name} expects a{'n integer' if kind == 'integer' else ' number'}, got {text!r}") \
                from None
    if kind == "bool":
        if t.lower() in ("true", "false"):
            return t.lower() == "true"
        raise ValueError(f"{name} expects true or false, got {text!r}")
    if kind in ("double[]", "string[]"):
        items = [x.strip() for x in t.strip("[]").split(",") if x.strip()]
        if kind == "string[]":
            return items
        try:
            return [float(x) for x in items]
        except ValueError:
            raise ValueError(f"{name} expects a list of numbers Q[,Q...], got {text!r}") from None
    return text  # string, "double or string" (duration: the node parses it), or a name the node will refuse


def markdown_table(extra_rows: tuple[str, ...] = (), table: tuple[Param, ...] = PLANNER) -> str:
    """The parameter table of a node's ``msg_docs`` page, generated from ``table`` (default :data:`PLANNER`);
    ``extra_rows`` follow the ``model`` row."""
    rows = ["| name | type | unit | range | default | description |", "|---|---|---|---|---|---|"]
    for p in table:
        default = "model's joint names" if p.name == "joint_names" else f"`{_default(p.default)}`"
        notes = p.doc + ("; read-only" if p.read_only else "") + ("; node only" if p.node_only else "")
        rows.append(f"| `{p.name}` | {p.type} | {p.unit} | {p.range_doc()} | {default} | {notes} |")
        if p.name == "model":
            rows.extend(extra_rows)
    return "\n".join(rows)


MODEL_PARAMETERS_ROW = ("| `model_parameters.<name>` | double | model units | finite, in the model's declared "
                        "domain (`> 0` for a sympy `positive=True` symbol) | model's nominal | the model parameter "
                        "the plan assumes, e.g. `model_parameters.k` |")
PLANT_MODEL_PARAMETERS_ROW = ("| `model_parameters.<name>` | double | model units | finite, in the model's declared "
                              "domain | model's nominal | the true plant value, e.g. `model_parameters.k:=1.3`; "
                              "read-only |")
#: node name -> the rows after its ``model`` row
EXTRA_ROWS: dict[str, tuple[str, ...]] = {"planner_node": (MODEL_PARAMETERS_ROW,),
                                         "plant_node": (PLANT_MODEL_PARAMETERS_ROW,), "recorder_node": ()}


def node_table(node: str) -> str:
    """The generated parameter table of ``msg_docs/<node>.md``."""
    return markdown_table(EXTRA_ROWS[node], TABLES[node])


def _default(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_default(x) for x in v) + "]"
    if isinstance(v, str):
        return f'"{v}"' if v == "" else v
    return f"{v:g}" if isinstance(v, float) else str(v)


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def replace_table(doc: str, node: str) -> str:
    """``doc`` (a node's msg_docs page) with its parameter table (the first ``| name |`` block) regenerated."""
    lines = doc.split("\n")
    first = next(i for i, line in enumerate(lines) if line.startswith("| name |"))
    last = first
    while last < len(lines) and lines[last].startswith("|"):
        last += 1
    return "\n".join(lines[:first] + node_table(node).split("\n") + lines[last:])


if __name__ == "__main__":
    import sys
    from pathlib import Path

    if sys.argv[1:2] == ["--write"]:  # python -m robust_planner.files.parameters --write msg_docs
        for name in TABLES:
            page = Path(sys.argv[2]) / f"{name}.md"
            page.write_text(replace_table(page.read_text(), name))
    else:
        print(node_table(sys.argv[1] if len(sys.argv) > 1 else "planner_node"))
