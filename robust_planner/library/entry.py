"""One library entry as a task: its content address, what travels to a worker, and what the worker returns.

A task is plain data (JSON types only): the entry's complete planner configuration
(:meth:`~robust_planner.files.config.PlannerConfig.as_parameters`, limits inlined) and, for a model file,
its source text, so that a worker on another machine plans it without the user's folder. The worker
(:func:`plan_entry`, run by a process pool or as a Ray task) writes a model file into a folder of its own
named by the file's SHA-256, loads the configuration, plans it **cold** (no warm start: the result depends on
nothing the worker planned before, so it is the same wherever and in whatever order it ran) and returns the
index row's figures, PLAN.json's content and the CSV table.

The content address (:func:`entry_key`) is the SHA-256 of the canonical JSON of what decides the plan: the
model (name, kind, the SHA-256 of its source file), every configuration value except where the model file
lies and the node-only settings, and the planner's version.
"""
from __future__ import annotations

import hashlib
import importlib
import json
import os
import re
import tempfile
import time
from functools import lru_cache
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import InfeasibleError, PlannerError
from ..files.config import PlannerConfig

__all__ = ["FORMAT", "entry_key", "signature", "task_of", "plan_entry", "FIGURES", "MOVE_KEYS"]

FORMAT = "robust_planner.library/1"
"""The format of index.json and of each entry's row file."""
FIGURES = ("tf", "cost", "peak_effort", "worst_energy", "goal_error")
"""An index row's plan figures (s, the cost J, model effort units, J, the goal error's norm)."""
RUNTIME_KEYS = ("start_from", "joint_states_topic", "max_state_age", "start_delay", "publish_effort")
"""Configuration values that do not change the plan (how a node starts it and what it publishes)."""


@lru_cache(maxsize=None)
def _builtin_digest(name: str) -> str:
    """SHA-256 of a shipped model's module file (read once per process: a node's lookup asks per request)."""
    module = importlib.import_module(f"robust_planner.models.{name}")
    return hashlib.sha256(Path(str(module.__file__)).read_bytes()).hexdigest()


def _model_identity(cfg: PlannerConfig) -> dict[str, str]:
    src = cfg.model.source
    kind = src.kind if src is not None else "builtin"
    digest = src.sha256 if src is not None else ""
    if not digest and kind == "builtin":  # the shipped module's file (the planner's version covers the rest)
        digest = _builtin_digest(src.ref if src is not None else cfg.model.name)
    return {"name": cfg.model.name, "kind": kind, "sha256": digest}


def _plan_values(cfg: PlannerConfig) -> dict[str, Any]:
    """The configuration values that decide the plan: no model path, no node-only settings, limits inlined."""
    values = {k: v for k, v in cfg.as_parameters().items() if k not in RUNTIME_KEYS and k != "model"}
    values["joint_limits_file"] = ""
    return values


def _digest(cfg: PlannerConfig, leave_out: tuple[str, ...] = ()) -> str:
    values = {k: v for k, v in _plan_values(cfg).items() if k not in leave_out}
    doc = {"planner": __version__, "model": _model_identity(cfg), "config": values}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def entry_key(cfg: PlannerConfig) -> str:
    """The content address of an entry (64 hex digits): the same request on the same model and planner
    version has the same key wherever it is planned."""
    return _digest(cfg)


MOVE_KEYS = ("start_positions", "goal_positions", "sample_period")
"""What a :func:`signature` leaves out: where the move goes, and how finely a node samples it."""


def signature(cfg: PlannerConfig) -> str:
    """What a planner node compares exactly to answer a request from a library entry: the key without
    :data:`MOVE_KEYS` (those are compared within a tolerance, or chosen by the node)."""
    return _digest(cfg, MOVE_KEYS)


def task_of(cfg: PlannerConfig, key: str, name: str) -> dict[str, Any]:
    """The task of an entry: its configuration and, for a model file, the file's name, digest and text."""
    params = {**_plan_values(cfg), "model": cfg.as_parameters()["model"], "start_from": "parameter"}
    src = cfg.model.source
    model_file = None
    if src is not None and src.kind == "file":
        path = Path(src.ref)
        model_file = {"name": path.name, "sha256": src.sha256, "text": path.read_text(encoding="utf-8")}
    return {"key": key, "name": name, "parameters": params, "model_file": model_file}


def _materialise(model_file: dict[str, str]) -> str:
    """The model file of a task in this worker's folder for it (``<tmp>/robust_planner_models/<sha256>/``)."""
    folder = Path(tempfile.gettempdir()) / "robust_planner_models" / model_file["sha256"]
    path = folder / model_file["name"]
    data = model_file["text"].encode("utf-8")
    if hashlib.sha256(data).hexdigest() != model_file["sha256"]:
        raise PlannerError(f"model file {model_file['name']}: its text does not match its SHA-256")
    if not path.is_file() or path.read_bytes() != data:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{model_file['name']}.{os.getpid()}"
        tmp.write_bytes(data)
        os.replace(tmp, path)
    return str(path)


_LIMITS: list[Any] = []


def _single_threaded() -> None:
    """One BLAS/OpenMP thread in this worker (once per process, the process's own limit): workers are the
    parallelism, two threads each would only contend for the cores (2x slower per entry here), and the
    results must not depend on a thread count (Ray's workers have one: OMP_NUM_THREADS=1)."""
    if not _LIMITS:
        from threadpoolctl import threadpool_limits

        _LIMITS.append(threadpool_limits(limits=1))


def plan_entry(task: dict[str, Any]) -> dict[str, Any]:
    """Plan one task (on a worker): ``{"key", "success", "status", "message", figures..., "plan", "csv",
    "seconds"}``; a failure (of the model file, the configuration or the solve) is a result with its message,
    never an exception."""
    from ..files.config import from_parameters
    from ..files.planio import plan_to_dict, profile_csv
    from ..util.outputs import clean_json

    _single_threaded()
    t0 = time.perf_counter()
    out: dict[str, Any] = {"key": task["key"], "success": False, "status": 2, "message": "",
                           **{f: None for f in FIGURES}, "plan": None, "csv": None}
    try:
        params = dict(task["parameters"])
        if task.get("model_file"):
            params["model"] = _materialise(task["model_file"])
        cfg = from_parameters(params, f"library entry {task['name']}")
        res = cfg.plan(warm_start=False)
        out.update(success=bool(res.success), status=int(res.status), message=res.message or res.summary())
        out.update(tf=float(res.duration), cost=clean_json(float(res.cost)),
                   peak_effort=clean_json(float(res.peak_effort)), worst_energy=clean_json(float(res.worst_energy)),
                   goal_error=clean_json(float(res.goal_error)))
        out["plan"] = plan_to_dict(res)
        if res.success:  # the summary without its solve time: a row is the same wherever it was planned
            out["message"] = re.sub(r", solve [0-9.]+ ms", "", res.summary())
            out["csv"] = profile_csv(res.profile(), cfg.sample_period, list(cfg.joint_names))
    except PlannerError as exc:
        out.update(status=1 if isinstance(exc, InfeasibleError) else 2, message=str(exc))
    except Exception as exc:  # noqa: BLE001 - the user's model code: any error, the entry's message
        out.update(status=1, message=f"{type(exc).__name__}: {exc}")
    out["seconds"] = time.perf_counter() - t0
    return out
