"""The solve process: same answers as in-process, budgets, stop, death (no DDS)."""
import os
import signal
import time

import numpy as np
import pytest
from conftest import wait_for

from robust_planner.files.config import load_config
from robust_planner.errors import PlannerError
from robust_planner.files.resources import config_file
from robust_planner.ros.worker import BudgetError, SolveWorker, solve


@pytest.fixture(scope="module")
def cfg():
    return load_config(config_file("flexible_joint.yaml"))


@pytest.fixture
def worker():
    w = SolveWorker(4096)
    yield w
    w.stop()


def test_the_process_answers_what_the_core_computes_in_process(cfg, worker):
    """Oracle: the same configuration solved in this process."""
    here = solve(cfg.as_parameters(), None)
    there = worker.solve(cfg.as_parameters(), None, timeout=120.0)
    assert there.success and here.success
    assert there.duration == pytest.approx(here.duration, rel=1e-12)
    np.testing.assert_allclose(there.samples.positions, here.samples.positions, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(there.samples.effort, here.samples.effort, rtol=1e-9, atol=1e-12)
    assert there.holding == here.holding and there.goal == here.goal
    start = [0.05, 0.02, 0.0, 0.1]  # a measured, moving start
    moving = worker.solve(cfg.as_parameters(), start, timeout=120.0)
    np.testing.assert_allclose(moving.samples.positions[0], start[:2], atol=1e-9)


@pytest.mark.parametrize("change, match", [
    ({"robust_parameters": "", "duration": "2.0", "effort_limit": 0.05}, "effort limit|cannot|infeasible|too small"),
    ({"model": "no_such_model"}, "unknown model 'no_such_model'"),
])
def test_failures_come_back_as_results_or_errors_and_the_process_carries_on(cfg, worker, change, match):
    params = {**cfg.as_parameters(), **change}
    try:
        out = worker.solve(params, None, timeout=120.0)
        assert not out.success and __import__("re").search(match, out.message + out.summary), out
    except PlannerError as exc:
        assert __import__("re").search(match, str(exc)), exc
    assert worker.solve(cfg.as_parameters(), None, timeout=120.0).success  # the same process, still serving


def test_time_budget_stops_the_solve_and_a_new_process_serves_the_next(cfg, worker):
    slow = cfg.with_(duration=4.0, robust_parameters=["k@0.7", "k@1.3"])  # the BVP alone takes half a minute
    worker.start()
    t0 = time.monotonic()
    with pytest.raises(BudgetError, match=r"over the time budget: no plan after 0.3 s \(solve_timeout\)"):
        worker.solve(slow.as_parameters(), None, timeout=0.3)
    assert time.monotonic() - t0 < 2.0
    assert worker.solve(cfg.as_parameters(), None, timeout=120.0).success


def test_memory_budget(cfg):
    # eight plant copies in a short move: a collocation mesh of 72 states far beyond 600 MiB
    heavy = cfg.with_(duration=4.0, robust_parameters=[f"k@{0.5 + 0.1 * i:.1f}" for i in range(8)])
    w = SolveWorker(600)
    try:
        with pytest.raises(BudgetError, match="over the memory budget of 600 MiB"):
            w.solve(heavy.as_parameters(), None, timeout=300.0)
        w.set_memory(4096)  # applies to the next solve: a new process
        assert w.solve(cfg.as_parameters(), None, timeout=120.0).success and w.memory_mib == 4096
    finally:
        w.stop()


def test_a_killed_process_is_reported_and_replaced(cfg, worker):
    worker.start()
    os.kill(worker._proc.pid, signal.SIGKILL)
    worker._proc.wait()
    assert worker.solve(cfg.as_parameters(), None, timeout=120.0).success  # restarted before the request


def _running(pid: int) -> bool:
    """The process computes (state R in /proc): the solve has started."""
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] == "R"
    except OSError:
        return False


def test_stop_ends_a_running_solve_at_once(cfg):
    import threading

    w = SolveWorker()
    slow = cfg.with_(duration=4.0, robust_parameters=["k@0.7", "k@1.3"])  # the BVP alone takes half a minute
    w.start()
    assert wait_for(lambda: not _running(w._proc.pid), 30.0)  # the core is loaded; the child waits
    got = {}

    def run():
        try:
            got["out"] = w.solve(slow.as_parameters(), None, timeout=300.0)
        except BudgetError as exc:
            got["err"] = str(exc)

    th = threading.Thread(target=run)
    th.start()
    assert wait_for(lambda: _running(w._proc.pid), 30.0)  # the child took the request (the search takes seconds)
    t0 = time.monotonic()
    w.stop()
    th.join(5.0)
    assert not th.is_alive() and time.monotonic() - t0 < 1.0
    assert "out" in got or "stopped" in got["err"], got
    with pytest.raises(BudgetError, match="stopped"):
        w.solve(cfg.as_parameters(), None, timeout=10.0)
