"""PlanRequest, PlanOptions and check(): a request is refused before any solving, saying what came."""
import math

import numpy as np
import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.errors import ModelError, PlanInputError
from robust_planner.methods.planning import plan
from robust_planner.methods.request import (AUTO, SEARCH_GOAL_TOL, SEARCH_MAX_NODES, SEARCH_TOL, PlanOptions,
                                            PlanRequest, check)


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(duration=0.0), PlanInputError, r"duration must be a number in \(0, 10000\] s"),
        (dict(duration=-1.0), PlanInputError, r"duration must be a number in \(0, 10000\] s"),
        (dict(duration=float("nan")), PlanInputError, r"duration must be a number in \(0, 10000\] s"),
        (dict(duration=True), PlanInputError, r"duration must be a number .* got True"),
        (dict(duration="soon"), PlanInputError, r"or 'auto', got 'soon'"),
        (dict(start=[0.1, 0.1, 0.0]), PlanInputError, r"start state must have shape \(4,\)"),
        (dict(goal=[0.0, float("inf"), 0.0, 0.0]), PlanInputError, "goal state must be finite"),
        (dict(robust=("c",)), ModelError, "has no parameter 'c'"),
        (dict(effort_limit=-1.0), PlanInputError, "effort limit must be"),
        (dict(effort_limit=math.inf), PlanInputError, "effort limit must be a finite number > 0"),
        (dict(nu=0.0), PlanInputError, "nu must be in"),
        (dict(nu=2.0), PlanInputError, r"nu must be in \(0, 1\], got 2.0"),
        (dict(parameters={"k": float("nan")}), PlanInputError, "parameter k must be finite"),
    ],
)
def test_bad_requests_raise_before_solving(fj, kwargs, exc, match):
    args = dict(start=FJ_START, goal=FJ_GOAL, duration=2.0)
    args.update(kwargs)
    options = PlanOptions(**{k: args.pop(k) for k in ("nu",) if k in args})
    with pytest.raises(exc, match=match):
        check(PlanRequest(fj, options=options, **args))
    with pytest.raises(exc, match=match):  # and plan() checks the same before solving
        plan(PlanRequest(fj, options=options, **args))


def test_a_checked_request_holds_arrays_and_the_parameters(fj):
    req = check(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ["k"], 2.5, {"k": 1.2}))
    assert isinstance(req.x0, np.ndarray) and req.x0.shape == (4,) and req.xf.tolist() == FJ_GOAL
    assert req.params == {**fj.parameter_values(), "k": 1.2} and req.robust == ("k",)
    assert (req.duration, req.effort_limit, req.nu) == (3.75, 2.5, PlanOptions().nu)


def test_auto_is_a_duration_to_find(fj):
    req = PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, effort_limit=2.5)
    assert req.auto and math.isnan(check(req).duration)
    assert not req.with_(duration=3.0).auto


def test_requests_are_values(fj):
    req = PlanRequest(fj, FJ_START, FJ_GOAL, 3.75)
    changed = req.with_options(tol=1e-4).with_(duration=4.0)
    assert (req.duration, req.options.tol) == (3.75, PlanOptions().tol)
    assert (changed.duration, changed.options.tol) == (4.0, 1e-4)
    with pytest.raises(AttributeError):
        req.duration = 1.0  # frozen


@pytest.mark.parametrize("options, want", [
    (PlanOptions(), (SEARCH_TOL, SEARCH_GOAL_TOL, SEARCH_MAX_NODES)),
    (PlanOptions(tol=1e-3, max_nodes=500), (1e-3, SEARCH_GOAL_TOL, 500)),
])
def test_a_search_probe_is_loose_but_never_tighter_than_asked(options, want):
    loose = options.loose()
    assert (loose.tol, loose.goal_tol, loose.max_nodes) == want
