"""The launcher's own logic without DDS: the demo's domain choice and its wait for the recorder."""
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest

from robust_planner.ros.launcher import _pick_domain, _wait_for_recorder


class _Graph:
    """A node stand-in: ``subscribed`` maps a topic to the node names subscribed to it."""

    def __init__(self, subscribed):
        self.subscribed = subscribed

    def get_subscriptions_info_by_topic(self, topic):
        return [SimpleNamespace(node_name=n) for n in self.subscribed.get(topic, [])]


@pytest.mark.parametrize("arg, env, expected, err", [
    (7, "99", 7, ""),
    (None, "42", 42, ""),
    (None, " 0 ", 0, ""),
    (None, "233", None, "ROS_DOMAIN_ID must be a number in 0..232, got '233'"),
    (None, "abc", None, "ROS_DOMAIN_ID must be a number in 0..232, got 'abc'"),
    (None, "-1", None, "ROS_DOMAIN_ID must be a number in 0..232, got '-1'"),
])
def test_pick_domain(monkeypatch, capsys, arg, env, expected, err):
    monkeypatch.setenv("ROS_DOMAIN_ID", env)
    assert _pick_domain(arg) == expected
    captured = capsys.readouterr().err
    assert (err in captured) if err else captured == ""
    assert captured.count("\n") <= 1


def test_pick_domain_without_one_is_private(monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    assert 120 <= _pick_domain(None) <= 200


def test_wait_for_recorder_returns_once_every_topic_is_subscribed():
    graph = _Graph({"/a": ["other", "recorder_node"], "/b": ["recorder_node"]})
    _wait_for_recorder(graph, ["/a", "/b"], timeout=1.0)


def test_wait_for_recorder_names_the_missing_topics():
    graph = _Graph({"/a": ["recorder_node"], "/b": ["someone_else"]})
    with pytest.raises(TimeoutError, match=r"recorder_node did not subscribe to /b within 0.2 s"):
        _wait_for_recorder(graph, ["/a", "/b"], timeout=0.2)


def test_wait_for_recorder_ends_at_once_when_the_recorder_exited():
    proc = subprocess.Popen([sys.executable, "-c", "raise SystemExit(3)"])
    proc.wait(30)
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match=r"recorder_node exited with code 3 before it subscribed to /a"):
        _wait_for_recorder(_Graph({}), ["/a"], timeout=30.0, proc=proc)
    assert time.monotonic() - t0 < 5.0  # not the 30 s timeout


def test_wait_for_recorder_says_why_the_recorder_exited(tmp_path):
    log = tmp_path / "recorder_node.log"
    log.write_text("[INFO] starting\nrecorder_node: /proc/x: cannot create the bag folder: No such file\n")
    proc = subprocess.Popen([sys.executable, "-c", "raise SystemExit(1)"])
    proc.wait(30)
    with pytest.raises(RuntimeError, match=r"exited with code 1 .*: recorder_node: /proc/x: cannot create the bag"):
        _wait_for_recorder(_Graph({}), ["/a"], timeout=30.0, proc=proc, log=log)
