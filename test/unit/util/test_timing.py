"""The time split: phases recorded inside a record, nested ones counted once, the rest as solve."""
import time

import pytest

from robust_planner.util import timing


def _busy(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def test_phases_add_up_and_a_nested_one_counts_once():
    t0 = time.perf_counter()
    with timing.record() as times:
        with timing.phase("derivation"):
            _busy(0.01)
            with timing.phase("compilation"):
                _busy(0.01)
        with timing.phase("derivation"):
            _busy(0.005)
    wall = time.perf_counter() - t0
    assert set(times) == {"derivation", "compilation"}
    assert times["compilation"] >= 0.01 and times["derivation"] >= 0.015  # the nested 0.01 s is not derivation's
    assert times["derivation"] + times["compilation"] <= wall


def test_without_a_record_a_phase_records_nothing():
    with timing.phase("derivation"):
        pass
    with timing.record() as times:
        pass
    assert times == {}


@pytest.mark.parametrize("times, total, expected", [
    ({}, 0.5, {"derivation": 0.0, "compilation": 0.0, "solve": 0.5, "validation": 0.0}),
    ({"validation": 0.1, "derivation": 0.2}, 0.5, {"derivation": 0.2, "compilation": 0.0, "solve": 0.2,
                                                   "validation": 0.1}),
    ({"derivation": 0.7}, 0.5, {"derivation": 0.7, "compilation": 0.0, "solve": 0.0, "validation": 0.0}),
    ({"sampling": 0.1}, 0.5, {"derivation": 0.0, "compilation": 0.0, "solve": 0.4, "validation": 0.0,
                              "sampling": 0.1}),
])
def test_the_split_orders_the_phases_and_leaves_the_rest_to_solve(times, total, expected):
    out = timing.split(times, total)
    assert list(out) == list(expected)
    assert out == pytest.approx(expected)


def test_a_plan_carries_its_split_summing_to_its_solve_time(fj):
    from conftest import FJ_GOAL, FJ_START
    from robust_planner.methods.planning import PlanRequest, plan

    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), 2.5))
    assert list(res.timings) == list(timing.PHASES)
    assert sum(res.timings.values()) == pytest.approx(res.solve_time_s, rel=1e-9)
    assert res.timings["validation"] > 0 and res.timings["solve"] > 0
