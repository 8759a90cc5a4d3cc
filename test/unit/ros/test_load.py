"""The burst tool's bookkeeping (no DDS): how a response is classified and how a burst is counted."""
from types import SimpleNamespace

import pytest

from robust_planner.ros.load import KINDS, Answer, BurstResult, burst, classify, main


@pytest.mark.parametrize("response, expected", [
    (SimpleNamespace(success=True, message="plan abc-1 from the measured state"), ("ok", "plan abc-1 from the measured state")),
    (SimpleNamespace(success=False, message="busy: 16 requests wait"), ("busy", "busy: 16 requests wait")),
    (SimpleNamespace(success=False, message="plan refused: stale"), ("refused", "plan refused: stale")),
    (SimpleNamespace(success=False, message="not busy: refused"), ("refused", "not busy: refused")),
    (SimpleNamespace(result=SimpleNamespace(successful=True, reason="")), ("ok", "")),
    (SimpleNamespace(result=SimpleNamespace(successful=False, reason="sample_period out of range")),
     ("refused", "sample_period out of range")),
    (SimpleNamespace(success=True), ("ok", "")),  # lifecycle ChangeState: no message
    (SimpleNamespace(current_state="active"), ("ok", "")),  # GetState: an answer is an answer
])
def test_a_response_is_classified_by_what_it_says(response, expected):
    assert classify(response) == expected


def test_a_burst_counts_each_kind_and_fails_on_a_lost_request():
    answers = [Answer(0, "ok", "plan", 0.1), Answer(1, "busy", "busy: 16", 0.01), Answer(2, "busy", "busy: 16", 0.02),
               Answer(3, "refused", "plan refused", 0.05)]
    r = BurstResult(list(answers))
    assert r.counts == {"ok": 1, "busy": 2, "refused": 1, "unanswered": 0} and list(r.counts) == list(KINDS)
    assert r.success and r.message == "4 requests: 1 ok, 2 busy, 1 refused, 0 never answered"
    r.answers.append(Answer(4, "unanswered", "no response within 120 s", None))
    assert not r.success and r.to_dict()["counts"]["unanswered"] == 1 and r.to_dict()["success"] is False


@pytest.mark.parametrize("kwargs, match", [
    ({"nodes": 0}, "nodes and calls must be integers >= 1, got nodes=0"),
    ({"calls": 2.5}, "got nodes=40, calls=2.5"),
    ({"timeout": 0.0}, "timeouts must be > 0 s, got timeout=0.0"),
    ({"discovery_timeout": -1.0}, "discovery_timeout=-1.0"),
])
def test_bad_counts_and_timeouts_are_refused_before_anything_starts(kwargs, match):
    with pytest.raises(ValueError, match=match):
        burst(**kwargs)


def test_the_cli_says_what_was_wrong_and_exits_2(capsys):
    assert main(["--nodes", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("robust_planner.ros.load: error: nodes and calls must be integers >= 1") and err.count("\n") == 1
