"""Collocation: a closed-form oracle, the paper's cases III and IV, validation by re-simulation and the failure paths."""
from pathlib import Path
import numpy as np
import pytest
from conftest import FJ_GOAL, FJ_START
from robust_planner.methods.evaluation import residual
from robust_planner.models import get_model
from robust_planner.methods.planning import PlanOptions, PlanRequest, Reason, Status, plan


HERE = Path(__file__).resolve().parents[2] / "models"


def _closed_form(q0, T):
    """Minimum-effort rest-to-rest move of q'' = -q + u from (q0, 0) to (0, 0).

    x = [q, v], e^{As} B = [sin s, cos s]^T, W(T) = int_0^T e^{As} B B^T e^{A^T s} ds,
    u(t) = B^T e^{A^T (T - t)} W^{-1} d with d = x_f - e^{AT} x0, J = d^T W^{-1} d / 2.
    """
    W = np.array([[T / 2 - np.sin(2 * T) / 4, np.sin(T) ** 2 / 2],
                  [np.sin(T) ** 2 / 2, T / 2 + np.sin(2 * T) / 4]])
    d = -np.array([q0 * np.cos(T), -q0 * np.sin(T)])
    nu = np.linalg.solve(W, d)

    def u(t):
        s = T - t
        return np.sin(s) * nu[0] + np.cos(s) * nu[1]

    return u, 0.5 * d @ nu


@pytest.mark.parametrize("q0, T", [(1.0, 2.0), (0.3, 5.0), (-2.0, 1.2)])
def test_linear_oscillator_matches_closed_form(q0, T):
    model = get_model(str(HERE / "linear_oscillator_model.py"))
    res = plan(PlanRequest(model, [q0, 0.0], [0.0, 0.0], T))
    assert res.success, res.message
    u_exact, J_exact = _closed_form(q0, T)
    t = np.linspace(0, T, 401)
    np.testing.assert_allclose(res.inputs(t)[:, 0], u_exact(t), rtol=1e-5, atol=1e-6 * abs(q0))
    assert res.cost == pytest.approx(J_exact, rel=1e-6)


@pytest.mark.slow
def test_paper_iii_robust_beats_nominal_everywhere(paper_iii):
    """Section III: lower peak residual at every k in [0.3, 1.7]; both reach the goal to 1e-6."""
    for res in paper_iii.values():
        assert res.success and res.goal_error < 1e-6
    nominal, robust = (paper_iii[k].profile() for k in ("nominal", "robust"))
    for k in np.linspace(0.3, 1.7, 15):
        if abs(k - 1.0) < 1e-9:
            continue
        rn, rr = residual(nominal, {"k": k}), residual(robust, {"k": k})
        assert rr.peak["mass"] < rn.peak["mass"], k


def test_paper_iv_constrained_plans_respect_the_limit(paper_iv):
    for name in ("nominal_constrained", "robust_constrained"):
        res = paper_iv[name]
        assert res.success, res.message
        u = res.inputs(np.linspace(0, res.duration, 200001))[:, 0]
        assert np.max(np.abs(u)) <= 2.5 + 1e-3
        assert np.max(np.abs(u)) > 2.5 - 1e-3  # the limit is active
    assert paper_iv["nominal"].peak_effort > 2.5
    assert paper_iv["robust"].peak_effort > 2.5


def test_paper_iv_residual_at_k_1_3(paper_iv):
    """Nominal constrained ~0.056 rad peak-to-peak (paper); robust constrained >= 3.4x less."""
    nom = residual(paper_iv["nominal_constrained"].profile(), {"k": 1.3})
    rob = residual(paper_iv["robust_constrained"].profile(), {"k": 1.3})
    assert nom.peak_to_peak["link"] == pytest.approx(0.056, rel=0.05)
    assert nom.peak_to_peak["link"] / rob.peak_to_peak["link"] >= 3.4


@pytest.mark.parametrize("name", ["nominal", "nominal_constrained", "robust", "robust_constrained"])
def test_every_plan_reaches_the_goal_on_the_nominal_model(paper_iv, name):
    res = paper_iv[name]
    assert res.success and res.goal_error < 1e-6 and res.max_bc_residual < 1e-9
    assert residual(res.profile(), None).end_error < 1e-6


def test_robust_plan_zeroes_its_sensitivities(paper_iv):
    res = paper_iv["robust_constrained"]
    S_end = res.sensitivities([res.duration])[0, :, 0]
    np.testing.assert_allclose(S_end, 0.0, atol=1e-8)


def test_start_equal_to_goal_is_the_trivial_plan(fj):
    res = plan(PlanRequest(fj, FJ_GOAL, FJ_GOAL, 2.0, ("k",), 2.5))
    assert res.success and res.cost == 0.0 and res.peak_effort == 0.0
    assert np.all(res.inputs(np.linspace(0, 2, 5)) == 0.0)


def test_effort_limit_too_small_fails_clearly(fj):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 2.0, effort_limit=0.05))
    assert not res.success and res.status in (1, 2)
    assert "far above the effort limit 0.05" in res.message


def test_non_convergence_is_reported_not_raised(fj):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), 2.5, options=PlanOptions(max_nodes=60)))
    assert not res.success and res.status is Status.NOT_CONVERGED and res.reason is Reason.BVP_DIVERGED
    assert "did not converge" in res.message
