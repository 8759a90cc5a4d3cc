"""The planner node's pieces that need no DDS: which parameters are the configuration's, and the reply its
solve thread hands back for one request, the latest measurement."""
import threading
import time

import pytest

from robust_planner.ros.planner_node import Latest, _limit_value, _ours, _Reply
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


class _Clock:
    """A settable ``time.monotonic`` for :class:`Latest`: the message's age without waiting for it to age."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_latest_never_received_answers_at_once():
    t0 = time.monotonic()
    assert Latest().get(5.0) is None
    assert time.monotonic() - t0 < 1.0  # no wait of max_age: nothing is on its way


def test_latest_fresh_is_returned_without_waiting():
    clock = _Clock()
    latest = Latest(clock)
    latest.put("a")
    clock.now = 0.25
    assert latest.get(5.0) == ("a", 0.25)


def test_latest_stale_waits_for_a_fresh_one():
    """A stale message (10 s old, max_age 5 s) waits: the fresh one put 0.3 s later from another thread is the
    answer (without the wait the stale one would come back at once)."""
    clock = _Clock()
    latest = Latest(clock)
    latest.put("old")
    clock.now = 10.0
    timer = threading.Timer(0.3, latest.put, ("new",))
    timer.start()
    try:
        assert latest.get(5.0) == ("new", 0.0)
    finally:
        timer.cancel()


def test_latest_stale_without_a_fresh_one_is_returned_stale_after_the_wait():
    clock = _Clock()
    latest = Latest(clock)
    latest.put("old")
    clock.now = 10.0
    t0 = time.monotonic()
    assert latest.get(0.2) == ("old", 10.0)
    assert time.monotonic() - t0 >= 0.2 - 1e-3  # it waited max_age for a fresh one


@pytest.mark.parametrize("limit, text", [(None, "0"), (2.5, "2.5"), ((0.6, 0.4), "0.6,0.4"), ([3.0, 2.0], "3,2")])
def test_the_diagnostics_carry_the_effort_limit_as_one_value_or_one_per_input(limit, text):
    assert _limit_value(limit) == text
