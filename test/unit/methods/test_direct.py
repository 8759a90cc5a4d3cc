"""Direct plans for plant copies: the boundary value problem's optimum as oracle, re-simulation, the fallback."""
import numpy as np
import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.methods.direct import augmented_plan, copies_plan
from robust_planner.methods.evaluation import residual
from robust_planner.methods.planning import plan, PlanRequest


def _copies(fj, *ks):
    p = fj.parameter_values()
    return p, [{**p, "k": k} for k in ks]


@pytest.mark.parametrize("tf", [5.0, 6.0])
def test_direct_copies_match_the_pmp_optimum(fj, tf):
    """Where the boundary value problem solves, both methods agree: the direct J within 1e-3 above it."""
    p, copies = _copies(fj, 0.7, 1.3)
    out = copies_plan(fj, FJ_START, FJ_GOAL, tf, p, copies)
    ref = plan(PlanRequest(fj, FJ_START, FJ_GOAL, tf, ("k@0.7", "k@1.3"), None))
    assert out.success and ref.success
    assert ref.cost <= out.cost <= ref.cost * (1 + 1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("robust, tf", [(("k",), 4.0), (("k", "k^2"), 5.0)])
def test_direct_sensitivity_conditions_match_the_pmp_optimum(fj, robust, tf):
    """The augmented system's end conditions in the direct transcription: where collocation solves the same
    first- (and second-) order problem, the direct J is within 1e-3 above its optimum, and near the nominal
    stiffness it leaves a hundredth of the nominal plan's residual energy."""
    p = fj.parameter_values()
    out = augmented_plan(fj, robust, FJ_START, FJ_GOAL, tf, p)
    ref = plan(PlanRequest(fj, FJ_START, FJ_GOAL, tf, robust, None))
    assert out.success and ref.success, out.message
    assert ref.cost <= out.cost * (1 + 1e-6) and out.cost <= ref.cost * (1 + 1e-3)
    from robust_planner.dynamics.profile import Profile

    t = np.linspace(0.0, tf, 2001)
    tr = out.trajectory
    assert tr.x.shape[1] == fj.n  # the model's states, not the augmented ones
    prof = Profile(fj, p, np.array(FJ_START), np.array(FJ_GOAL), tf, t, tr.states(t), tr.inputs(t), tr.inputs,
                   tr.states)
    nominal = plan(PlanRequest(fj, FJ_START, FJ_GOAL, tf, (), None)).profile()
    for k in (0.98, 1.02):  # a first-order robust plan leaves a residual of fourth order in dk, the nominal of second
        assert residual(prof, {"k": k}).residual_energy < residual(nominal, {"k": k}).residual_energy / 100


@pytest.mark.parametrize("tf", [4.0, 3.5])
@pytest.mark.slow
def test_direct_copies_where_the_bvp_fails(fj, tf):
    """Every plant ends at the goal: checked by the offline evaluation (solve_ivp), not by the method itself."""
    p, copies = _copies(fj, 0.7, 1.3)
    out = copies_plan(fj, FJ_START, FJ_GOAL, tf, p, copies)
    assert out.success, out.message
    from robust_planner.dynamics.profile import Profile

    t = np.linspace(0.0, tf, 2001)
    tr = out.trajectory
    prof = Profile(fj, p, np.array(FJ_START), np.array(FJ_GOAL), tf, t, tr.states(t), tr.inputs(t), tr.inputs,
                   tr.states)
    for k in (0.7, 1.0, 1.3):
        r = residual(prof, {"k": k})
        assert r.end_error <= 1e-6 and r.residual_energy <= 1e-10, (k, r.end_error)


@pytest.mark.slow
def test_the_planner_falls_back_to_the_direct_method(fj):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 4.0, ("k@0.7", "k@1.3"), None))
    assert res.success and res.trajectory is not None
    assert "solved by the direct method" in res.message and "boundary value problem had failed" in res.message
    assert res.goal_error <= 1e-6
