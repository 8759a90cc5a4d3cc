"""Redundant and unreachable end conditions (rank of the sensitivity map)."""
import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.methods.planning import plan, PlanRequest


@pytest.mark.parametrize(
    "robust, redundant, unreachable",
    [
        ((), [], []),
        (("k",), ["d(q2)/d(k)", "d(w2)/d(k)"], []),
        (("k", "J2"), ["d(q2)/d(k)", "d(w2)/d(k)", "d(w1)/d(J2)", "d(w2)/d(J2)"],
         ["d(q1)/d(J2)", "d(q2)/d(J2)"]),
    ],
)
def test_flexible_joint_conditions(fj, robust, redundant, unreachable):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, robust, 2.5))
    assert res.success, res.message
    assert [d.name for d in res.conditions.redundant] == redundant
    assert [d.name for d in res.conditions.unreachable] == unreachable


def test_k_redundancy_is_the_momentum_and_centre_of_mass(fj, paper_iv):
    """k is an internal force: J1 S_q1 + J2 S_q2 and J1 S_w1 + J2 S_w2 stay zero."""
    res = paper_iv["robust_constrained"]
    combos = [d.combination for d in res.conditions.dropped]
    assert combos == [{"d(q1)/d(k)": pytest.approx(1.0), "d(q2)/d(k)": pytest.approx(1.0)},
                      {"d(w1)/d(k)": pytest.approx(1.0), "d(w2)/d(k)": pytest.approx(1.0)}]
    S = res.sensitivities([0.0, 1.0, 2.0, 3.75])[:, :, 0]
    assert abs(S[:, 0] + S[:, 1]).max() < 1e-6  # centre of mass, J1 = J2 = 1


def test_unreachable_j2_condition_is_the_travel(fj):
    """With J2 uncertain, J1 S_q1 + J2 S_q2 + q2 is conserved: S_q2(tf) must carry the travel."""
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("J2",)))
    assert res.success, res.message
    (miss,) = res.conditions.unreachable
    assert miss.name == "d(q2)/d(J2)"
    assert miss.fixed_value == pytest.approx(0.1, rel=1e-6)
    assert miss.combination == {"q2": pytest.approx(1.0), "d(q1)/d(J2)": pytest.approx(1.0),
                                "d(q2)/d(J2)": pytest.approx(1.0)}
    assert "out of reach" in miss.reason
    assert [d.name for d in res.conditions.redundant] == ["d(w2)/d(J2)"]
