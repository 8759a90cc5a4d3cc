"""Warm starts: the store of the last plan per problem class, and the plans it starts (oracle: the cold path)."""
import numpy as np
import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.methods import bvp, collocation, warm
from robust_planner.methods.planning import PlanOptions, PlanRequest, plan
from robust_planner.models import get_model

COLD = PlanOptions(warm_start=False)


@pytest.fixture
def store(monkeypatch):
    """An empty process store for the test."""
    fresh = warm.WarmStarts()
    monkeypatch.setattr(warm, "STORE", fresh)
    return fresh


@pytest.fixture(scope="module")
def plans():
    fj = get_model("flexible_joint")
    return fj, {"robust": plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), options=COLD)),
                "limited": plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), 2.5, options=COLD)),
                "nominal": plan(PlanRequest(fj, FJ_START, FJ_GOAL, 2.0, options=COLD))}


@pytest.mark.parametrize("name, robust, limited, nu, found", [
    ("robust", ("k",), False, None, True),
    ("robust", ("k",), True, None, False),  # the limited class is another system
    ("robust", ("J2",), False, None, False),
    ("robust", ("k",), False, 1e-2, False),  # another smoothing
    ("limited", ("k",), True, None, True),
    ("nominal", (), False, None, True),
])
def test_the_store_keeps_a_plan_for_its_class_only(store, plans, name, robust, limited, nu, found):
    fj, by_name = plans
    res = by_name[name]
    store.remember(res)
    got = store.recall(fj, robust, limited, res.nu if nu is None else nu)
    assert (got is res) if found else (got is None)
    assert store.recall(get_model("flexible_joint_position"), robust, limited, res.nu) is None


def test_the_store_forgets_the_least_recently_used_class(plans):
    fj, by_name = plans
    small = warm.WarmStarts(capacity=2)
    for name in ("robust", "limited"):
        small.remember(by_name[name])
    assert small.recall(fj, ("k",), False, by_name["robust"].nu) is by_name["robust"]  # now the most recent
    small.remember(by_name["nominal"])
    assert len(small) == 2
    assert small.recall(fj, ("k",), True, by_name["limited"].nu) is None
    assert small.recall(fj, ("k",), False, by_name["robust"].nu) is by_name["robust"]
    with pytest.raises(ValueError, match="capacity must be >= 1, got 0"):
        warm.WarmStarts(capacity=0)


def test_a_failed_plan_is_not_remembered(store):
    fj = get_model("flexible_joint")
    failed = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 1.0, ("k",), 0.05, options=COLD))
    assert not failed.success
    store.remember(failed)
    assert len(store) == 0


@pytest.mark.parametrize("limit, start_scale", [(None, 1.0), (None, 1.2), (2.5, 1.0), (2.5, 1.05)])
def test_a_warm_plan_is_the_cold_plan(store, monkeypatch, limit, start_scale):
    """The next request of a class starts from the last plan (one solve on its mesh) and gives the cold J."""
    fj = get_model("flexible_joint")
    first = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), limit))
    assert first.success and len(store) == 1
    start = np.asarray(FJ_START, dtype=float) * start_scale
    solves = []
    real = bvp.solve
    monkeypatch.setattr(bvp, "solve", lambda *a, **k: solves.append(a[1].size) or real(*a, **k))
    warm_res = plan(PlanRequest(fj, start, FJ_GOAL, 3.75, ("k",), limit))
    assert warm_res.success, warm_res.message
    assert solves == [first.mesh_size], "one solve, on the last plan's mesh"
    kept = store.recall(fj, ("k",), limit is not None, first.nu)  # the plan before planning() added its timings
    assert kept.cost == first.cost and kept.mesh_size == first.mesh_size, "a warm plan is not remembered"
    cold = plan(PlanRequest(fj, start, FJ_GOAL, 3.75, ("k",), limit, options=COLD))
    assert warm_res.cost == pytest.approx(cold.cost, rel=1e-7)
    assert warm_res.goal_error < 1e-6  # validated by re-simulation, as every plan


def test_a_warm_solve_that_fails_falls_back_to_the_cold_path(store, monkeypatch):
    fj = get_model("flexible_joint")
    plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",)))
    monkeypatch.setattr(collocation, "WARM_NODES", 0.5)  # the warm solve may not even keep its mesh: it fails
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 4.0, ("k",)))
    cold = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 4.0, ("k",), options=COLD))
    assert res.success and res.cost == cold.cost


def test_an_explicit_guess_or_warm_start_off_ignores_the_store(store, monkeypatch):
    fj = get_model("flexible_joint")
    plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",)))
    monkeypatch.setattr(collocation, "_warm", lambda *a: pytest.fail("the store was used"))
    assert plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), options=COLD)).success
    other = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 4.0, ("k",), options=COLD))
    assert plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), options=PlanOptions(guess=other))).success
