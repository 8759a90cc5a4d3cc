"""The planner node's pieces that need no DDS: which parameters are the configuration's, and the reply its
solve thread hands back for one request."""
import pytest

from robust_planner.ros.planner_node import _ours, _Reply
from robust_planner.ros.worker import SolveOutcome


@pytest.mark.parametrize("name, ours", [("duration", True), ("robust_parameters", True), ("model_parameters.k", True),
                                        ("queue_depth", False), ("use_sim_time", False)])
def test_the_configurations_parameters_are_told_from_the_nodes(name, ours):
    assert _ours(name) is ours


@pytest.mark.parametrize("reply, message", [
    (_Reply(None, "plan refused: stale state"), "plan refused: stale state"),
    (_Reply(SolveOutcome(False, "infeasible: ...", "plan failed: infeasible: ...")), "infeasible: ..."),
    (_Reply(SolveOutcome(True, "", "fj: robust to k, tf=3.75 s")), "fj: robust to k, tf=3.75 s"),
])
def test_a_reply_says_why_there_is_no_plan_or_what_the_plan_is(reply, message):
    assert reply.message == message
