"""The built-in flexible joint: its dynamics are the paper's eq. 23, written out by hand."""
import sympy as sp
from robust_planner.models import get_model


def test_flexible_joint_dynamics_match_eq_23():
    m = get_model("flexible_joint")
    q1, q2, w1, w2 = m.states
    u = m.inputs[0]
    J1, J2, k = m.params
    dq = q2 - q1
    expected = sp.Matrix([w1, w2, (k * dq + k * dq**3 + u) / J1, (-k * dq - k * dq**3) / J2])
    assert sp.simplify(m.f - expected) == sp.zeros(4, 1)
