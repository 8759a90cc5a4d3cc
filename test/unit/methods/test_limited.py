"""Limited plans end to end (robust_planner.methods.limited): the refusal a speed limit decides at once, a free plan that keeps the limits, the binding limit and the shortest feasible duration of a failed one."""
from pathlib import Path

import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.files.config import load_config
from robust_planner.methods import constrained
from robust_planner.methods.planning import PlanRequest, Status, plan
from robust_planner.methods.result import STATUS_INFEASIBLE

ROOT = Path(__file__).resolve().parents[3]


BELT = ROOT / "test" / "models" / "belt_drive.yaml"


@pytest.fixture(scope="module")
def belt():
    """The damped belt drive with its joint limits (test/models/belt_drive.yaml; not a built-in)."""
    return load_config(BELT)


@pytest.mark.slow
def test_a_duration_too_short_names_the_binding_limit_and_the_shortest(belt):
    res = belt.with_(duration=1.5).plan()
    assert not res.success and res.status == STATUS_INFEASIBLE
    assert "binding: stretch position in [-0.015, 0.015] m" in res.message
    shortest = float(res.message.rsplit("shortest feasible duration ", 1)[1].split(" s")[0])
    assert 1.5 < shortest < 1.8
    ok = belt.with_(duration=shortest).plan()
    assert ok.success, ok.message


@pytest.mark.slow
def test_duration_auto_finds_the_shortest_feasible_plan(belt):
    res = belt.with_(duration="auto").plan()
    assert res.success, res.message
    assert max(u.use for u in res.limit_use if "effort" not in u.label) > 0.99
    below = plan(PlanRequest(belt.model, belt.start_state, belt.goal_state, res.duration - 0.01, belt.robust_terms, belt.limit, belt.parameters, belt.joint_limits))
    assert not below.success


def _limits(fj, mapping):
    from robust_planner.methods.limits import parse_joint_limits

    return parse_joint_limits(fj, ["motor", "link"], mapping)


def test_a_speed_limit_that_rules_the_duration_out_is_refused_without_solving(fj, monkeypatch):
    # the motor moves 0.1 rad; at 0.02 rad/s that takes 5 s at least: a 3.75 s plan is refused at once
    monkeypatch.setattr(constrained, "solve", lambda *a, **k: pytest.fail("the limited direct method was run"))
    lim = _limits(fj, {"motor": {"has_velocity_limits": True, "max_velocity": 0.02}})
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), 2.5, limits=lim))
    assert not res.success and res.status is Status.INFEASIBLE
    assert "motor velocity" in res.message and "needs at least 5 s for this move" in res.message


def test_a_free_plan_that_keeps_the_limits_is_the_plan(fj, monkeypatch):
    monkeypatch.setattr(constrained, "solve", lambda *a, **k: pytest.fail("the limited direct method was run"))
    lim = _limits(fj, {"motor": {"has_velocity_limits": True, "max_velocity": 5.0}})
    free = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), 2.5))
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), 2.5, limits=lim))
    assert res.success and res.cost == free.cost and res.trajectory is None  # the collocation plan itself
    assert "the joint limits are not active" in res.message
    (use,) = [u for u in res.limit_use if u.label.startswith("motor velocity")]
    assert 0.0 < use.use < 1.0


@pytest.mark.parametrize("vmax, amax, expected", [
    # per axis: d / v + v / a when the speed limit is reached (d >= v^2 / a), else 2 sqrt(d / a); the move's
    # minimum time is the slower axis's (x: 1 m, y: 0.5 m)
    ((0.6, 0.4), (2.0, 0.5), max(1.0 / 0.6 + 0.6 / 2.0, 0.5 / 0.4 + 0.4 / 0.5)),  # y at its speed limit
    ((0.4, 10.0), (2.0, 2.0), max(1.0 / 0.4 + 0.4 / 2.0, 2 * (0.5 / 2.0) ** 0.5)),  # x at its speed limit
])
def test_the_shortest_move_under_speed_limits_is_one_free_time_solve(vmax, amax, expected):
    """Two unit masses (x'' = u1, y'' = u2), |u_i| <= a_i, |v_i| <= v_i: the closed-form minimum time, found by
    one NLP with the duration free (a piecewise-linear input ramps over an interval where the bang-bang input
    jumps: a little above the closed form)."""
    import numpy as np

    from conftest import two_masses
    from robust_planner.methods.limits import parse_joint_limits
    from robust_planner.methods.planning import AUTO

    masses = two_masses()
    limits = parse_joint_limits(masses, ["a", "b"], {
        j: {"has_velocity_limits": True, "max_velocity": v, "has_effort_limits": True, "max_effort": a}
        for j, v, a in zip(("a", "b"), vmax, amax)})
    res = plan(PlanRequest(masses, np.zeros(4), [1.0, 0.5, 0.0, 0.0], AUTO, (), limits.effort_limit(None), None,
                           limits))
    assert res.success, res.message
    assert "one free-time solve" in res.message
    assert expected <= res.duration <= expected * 1.002  # measured: 2e-4 and 1e-3 above
    assert all(u.use <= 1 + constrained.LIMIT_RTOL for u in res.limit_use)


def test_a_free_time_plan_that_breaks_a_limit_between_its_points_is_the_floor_of_the_search(fj, monkeypatch):
    """The search by fixed durations takes over above the free-time plan's duration, starting from it."""
    import numpy as np

    from robust_planner.methods.limits import parse_joint_limits
    from robust_planner.methods.planning import AUTO

    real = constrained.solve_free_time
    seen = []

    def breaks_a_limit(prob, lower, upper, warm=None):
        out = real(prob, lower, upper, warm)
        seen.append(out.trajectory.knots[-1])
        return constrained.LimitedOutcome(False, False, "the re-simulated plan exceeds a limit", out.trajectory,
                                          out.goal_error, out.end_error, out.cost, out.peak_effort, out.use)

    monkeypatch.setattr(constrained, "solve_free_time", breaks_a_limit)
    limits = parse_joint_limits(fj, ["motor", "link"], {"motor": {"has_velocity_limits": True, "max_velocity": 0.5}})
    res = plan(PlanRequest(fj, np.array(FJ_START), np.array(FJ_GOAL), AUTO, ("k",), 2.5, None, limits))
    assert res.success and "shortest feasible duration under the limits, to 0.001 s" in res.message
    assert seen and seen[0] <= res.duration <= seen[0] + 0.01
    assert res.duration == pytest.approx(3.6671, abs=1e-3)
