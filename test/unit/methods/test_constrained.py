"""robust_planner.methods.constrained and robust_planner.methods.limited: plans under joint limits, checked by oracles that do not
share the planner's code (scipy's DOP853 on the model, central differences for S(tf), JTC's spline)."""
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from robust_planner.files.config import load_config
from robust_planner.methods.constrained import LIMIT_RTOL
from robust_planner.methods.planning import diagnose
from robust_planner.methods.result import STATUS_INFEASIBLE
from robust_planner.methods.planning import AUTO, plan, PlanRequest

ROOT = Path(__file__).resolve().parents[3]
BELT = ROOT / "test" / "models" / "belt_drive.yaml"
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def belt():
    return load_config(BELT)




def _simulate(model, params, res, t, overrides=None):
    """The plan's input on the model, by DOP853 (rtol 1e-11): states at ``t``, shape (len(t), n)."""
    pp = {**params, **(overrides or {})}
    p = [pp[nm] for nm in model.param_names]
    f = sp.lambdify((model.states, model.inputs, model.params), list(model.f))
    knots = res.trajectory.knots
    sol = solve_ivp(lambda tt, x: f(x, res.inputs(np.array([tt]))[0], p), (0, res.duration), res.start,
                    method="DOP853", rtol=1e-11, atol=1e-12, t_eval=t, max_step=float(knots[1] - knots[0]))
    return sol.y.T


def _peaks(model, joints, x):
    out = {}
    for name, j in zip(joints, model.joints):
        out[f"{name} velocity"] = float(np.abs(x[:, model.state_index(j.velocity)]).max())
    return out


def test_the_limits_are_met_on_an_independent_simulation_and_bind(belt):
    res = belt.plan()
    assert res.success, res.message
    model = belt.model
    t = np.linspace(0.0, res.duration, int(res.duration / 1e-3) + 1)
    x = _simulate(model, belt.parameters, res, t)
    vmax = float(np.abs(x[:, 2]).max())
    stretch = float(np.abs(x[:, 1] - x[:, 0]).max())
    assert vmax <= 0.2 * (1 + LIMIT_RTOL) and stretch <= 0.015 * (1 + LIMIT_RTOL)
    assert max(vmax / 0.2, stretch / 0.015) > 0.99  # a limit is active: the test could fail
    np.testing.assert_allclose(x[-1], res.goal, atol=1e-6)
    # robust to k: dx(tf)/dk = 0, by central differences on the independent simulation
    dk = 1e-3 * belt.parameters["k"]
    ends = [_simulate(model, belt.parameters, res, t[-1:], {"k": belt.parameters["k"] + s})[-1] for s in (dk, -dk)]
    assert np.abs((ends[0] - ends[1]) / (2 * dk)).max() < 1e-4
    # the plan's own report matches the oracle
    use = {u.label: u for u in res.limit_use}
    assert use["motor velocity"].use == pytest.approx(vmax / 0.2, rel=1e-3)
    assert use["stretch position"].use == pytest.approx(stretch / 0.015, rel=1e-3)
    # without the limits the same request exceeds them
    free = belt.with_(joint_limits={}, joint_limits_file="").plan()
    xf = _simulate(model, belt.parameters, free, t) if free.trajectory is not None else free.states(t)
    assert np.abs(xf[:, 1] - xf[:, 0]).max() > 0.015 * 1.2


def test_the_jtc_spline_through_the_published_points_meets_the_limits(belt):
    pytest.importorskip("trajectory_msgs")
    sys.path.insert(0, str(ROOT / "test"))
    import jtc
    from robust_planner.dynamics.profile import sample
    from robust_planner.ros.messages import samples_to_trajectory

    res = belt.plan()
    msg = samples_to_trajectory(sample(res.profile(), belt.sample_period, list(belt.joint_names), exact_end=True),
                                [0, 1], False)
    grid = np.arange(0.0, res.duration, 1e-3)
    states = np.array([np.concatenate(jtc.sample(msg, t)[:2]) for t in grid])  # positions (2), velocities (2)
    assert np.abs(states[:, 2]).max() <= 0.2 * (1 + LIMIT_RTOL)
    assert np.abs(states[:, 1] - states[:, 0]).max() <= 0.015 * (1 + LIMIT_RTOL)






def test_the_flexible_joint_acceptance_case():
    """The issue's numbers: |u| <= 2.5, |w1| <= 0.5 and |q2 - q1| <= 0.12, robust to k."""
    from robust_planner.methods.limits import parse_joint_limits
    from robust_planner.models import get_model

    m = get_model("flexible_joint")
    jl = parse_joint_limits(m, ["motor", "link"], {"motor": {"has_velocity_limits": True, "max_velocity": 0.5},
                                                   "deflection": {"has_position_limits": True,
                                                                  "min_position": -0.12, "max_position": 0.12}})
    x0, xf = m.rest_state([0.1]), m.rest_state([0.0])
    at = plan(PlanRequest(m, x0, xf, 3.75, ("k",), 2.5, limits=jl))
    assert at.status == STATUS_INFEASIBLE
    assert "binding: deflection position" in diagnose(at, t_max=5.0)
    auto = plan(PlanRequest(m, x0, xf, AUTO, ("k",), 2.5, limits=jl))
    assert auto.success and 3.8 < auto.duration < 3.95, auto.message


def test_a_worst_case_plan_meets_the_limits_on_every_plant_of_its_range():
    from robust_planner.methods.limits import parse_joint_limits
    from robust_planner.models import get_model

    m = get_model("flexible_joint")
    jl = parse_joint_limits(m, ["motor", "link"], {"motor": {"has_velocity_limits": True, "max_velocity": 0.5}})
    res = plan(PlanRequest(m, m.rest_state([0.1]), m.rest_state([0.0]), 3.75, ("k=0.7:1.3",), 2.5, limits=jl))
    assert res.success, res.message
    t = np.linspace(0.0, res.duration, 3751)
    for k in (0.7, 0.85, 1.0, 1.15, 1.3):
        x = _simulate(m, res.parameters, res, t, {"k": k})
        assert np.abs(x[:, 2]).max() <= 0.5 * (1 + LIMIT_RTOL), k
    assert res.worst_energy < 1e-4
