"""Plan, Status and Reason: one result type, its status an int on the wire, its request recoverable."""
import json

import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.methods.request import PlanOptions, PlanRequest, check
from robust_planner.methods.result import Plan, PlanResult, Reason, Status, outcome


@pytest.mark.parametrize("status, success", [(Status.SUCCESS, True), (Status.NOT_CONVERGED, False),
                                             (Status.VALIDATION_FAILED, False), (Status.INFEASIBLE, False)])
def test_success_follows_the_status(fj, status, success):
    res = outcome(check(PlanRequest(fj, FJ_START, FJ_GOAL, 3.0, ("k",), 2.5)), status, "why")
    assert (res.success, res.status, res.reason) == (success, status, Reason.NONE)
    assert res.summary().startswith("plan failed: why") != success


def test_the_status_is_an_int_in_json_and_text():
    assert json.dumps({"status": Status.INFEASIBLE}) == '{"status": 3}'
    assert f"{Status.VALIDATION_FAILED}" == "2" and Status(1) is Status.NOT_CONVERGED


def test_a_plan_gives_back_its_request(fj):
    req = check(PlanRequest(fj, FJ_START, FJ_GOAL, 3.0, ("k",), 2.5, {"k": 1.1}, options=PlanOptions(nu=1e-6)))
    again = outcome(req, Status.SUCCESS, "").as_request(duration=4.0)
    assert (again.duration, tuple(again.robust), again.effort_limit, again.options.nu) == (4.0, ("k",), 2.5, 1e-6)
    assert again.parameters["k"] == 1.1 and list(again.start) == FJ_START


def test_the_former_name_is_the_same_type():
    assert PlanResult is Plan
