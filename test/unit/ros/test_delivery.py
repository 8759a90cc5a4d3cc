"""A dropped service response is sent again (robust_planner.ros.delivery), with a stand-in for rclpy's Service
whose middleware drops the first sends the way rmw_fastrtps does (rclpy's RuntimeWarning); no DDS."""
import threading
import warnings

import pytest

from robust_planner.ros import delivery
from robust_planner.ros.delivery import DROPPED, make_patient, resend, send_once


class _Middleware:
    """Drops the first ``drops`` sends with rclpy's warning; records what it delivered."""

    def __init__(self, drops=0, fail_after=None):
        self.drops, self.fail_after, self.sent, self.tries = drops, fail_after, [], 0
        self.done = threading.Event()

    def send(self, response, header):
        self.tries += 1
        if self.fail_after is not None and self.tries > self.fail_after:
            raise RuntimeError("InvalidHandle: the service is destroyed")
        if self.tries <= self.drops:
            warnings.warn(f"{DROPPED}: client will not receive response, at ./src/rmw_response.cpp:153",
                          RuntimeWarning)
            return
        self.sent.append((response, header))
        self.done.set()


class _Service:
    """What ``Node.create_service`` returns, as far as :func:`make_patient` sees it."""

    srv_name = "/planner_node/plan"

    def __init__(self, middleware):
        self.middleware = middleware

    def send_response(self, response, header):
        self.middleware.send(response, header)


class _Log:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))


@pytest.fixture
def fast(monkeypatch):
    monkeypatch.setattr(delivery, "RESEND_PERIOD", 0.001)
    monkeypatch.setattr(delivery, "RESEND_WINDOW", 0.5)


@pytest.mark.parametrize("drops, delivered", [(0, True), (1, False)])
def test_send_once_tells_a_dropped_response(drops, delivered):
    mw = _Middleware(drops)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the middleware's warning must not escape
        assert send_once(mw.send, "r", "h") is delivered
    assert mw.sent == ([("r", "h")] if delivered else [])


def test_other_warnings_are_issued_again():
    def send(response, header):
        warnings.warn("something else", UserWarning)

    with pytest.warns(UserWarning, match="something else"):
        assert send_once(send, "r", "h")


@pytest.mark.parametrize("drops, fail_after, delivered, tries, level", [
    (3, None, True, 4, "info"),  # the client's discovery catches up on the fourth try
    (10**9, None, False, None, "warning"),  # never: given up after the window, with a warning
    (2, 1, False, 2, None),  # the service destroyed meanwhile: nothing to answer, nothing logged
])
def test_resend(fast, drops, fail_after, delivered, tries, level):
    mw, log = _Middleware(drops, fail_after), _Log()
    assert not send_once(mw.send, "r", "h")  # the first, dropped send
    assert resend(mw.send, "r", "h", "/x", log) is delivered
    assert mw.sent == ([("r", "h")] if delivered else [])  # never twice
    if tries is not None:
        assert mw.tries == tries
    assert [lvl for lvl, _ in log.lines] == ([level] if level else [])


def test_a_patient_service_answers_a_dropped_response_later(fast):
    mw, log = _Middleware(drops=2), _Log()
    srv = make_patient(_Service(mw), log)
    assert isinstance(srv, _Service) and type(srv).__name__ == "Patient_Service"
    assert make_patient(srv, log) is srv and type(srv).__mro__.count(_Service) == 1  # twice is once
    srv.send_response("r", "h")  # returns at once; the resend runs on its own thread
    assert mw.done.wait(10.0)
    assert mw.sent == [("r", "h")] and mw.tries == 3
    assert log.lines and "try 3" in log.lines[0][1]


def test_a_delivered_response_starts_no_resend(fast):
    mw = _Middleware()
    before = threading.active_count()
    make_patient(_Service(mw), _Log()).send_response("r", "h")
    assert mw.sent == [("r", "h")] and threading.active_count() == before


def test_every_node_of_the_package_is_a_serving_node():
    from robust_planner.ros.delivery import ServingNode
    from robust_planner.ros.planner_lifecycle_node import PlannerLifecycleNode
    from robust_planner.ros.planner_node import PlannerNode
    from robust_planner.ros.plant_node import PlantNode
    from robust_planner.ros.recorder_node import RecorderNode

    for cls in (PlannerNode, PlannerLifecycleNode, PlantNode, RecorderNode):
        assert issubclass(cls, ServingNode), cls
