"""robust_planner.methods.effort: one bound per effort input, checked, and honoured by every method.

The oracle is the pair of unit masses of ``conftest.two_masses`` (x'' = u1, y'' = u2), whose axes do not
interact: each input's minimum-effort move under its own bound has a closed form here (below), and the shortest
move under bounds ``g1, g2`` is ``max_i 2 sqrt(d_i / g_i)`` (bang-bang on the slower axis)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from conftest import two_masses
from robust_planner.errors import PlanInputError
from robust_planner.methods import effort
from robust_planner.methods.limits import parse_joint_limits
from robust_planner.methods.planning import PlanRequest, plan

MOVE = np.array([1.0, 0.5, 0.0, 0.0])  # x by 1 m, y by 0.5 m, rest to rest


@pytest.fixture(scope="module")
def masses():
    return two_masses()


@pytest.mark.parametrize("value, expected", [
    (None, None),
    (2.5, 2.5),
    (3, 3.0),
    ((2.0, 0.5), (2.0, 0.5)),
    ([2.0, 0.5], (2.0, 0.5)),
    (np.array([2.0, 0.5]), (2.0, 0.5)),
    (np.array(2.5), 2.5),  # a 0-d array is one number
    (np.float64(2.5), 2.5),
    ((0.5, 0.5), 0.5),  # equal bounds: one number, planned and written as one
])
def test_a_value_becomes_one_bound_or_one_per_input(masses, value, expected):
    out = effort.normalised(masses, value)
    assert out == expected and type(out) is type(expected)


@pytest.mark.parametrize("value, match", [
    (0.0, r"effort limit must be a finite number > 0 or none, got 0.0"),
    (-1.0, r"got -1.0"),
    (math.nan, r"got nan"),
    (math.inf, r"got inf"),
    ("2", r"got '2'"),
    (True, r"got True"),
    ((1.0, 2.0, 3.0), r"expected one bound or 2 \(one per effort input u1, u2\), got 3"),
    ((1.0, -2.0), r"effort limit of u2 must be a finite number > 0 or none, got -2.0"),
    ((1.0, None), r"effort limit of u2 must be .*got None"),
])
def test_a_bad_limit_says_what_was_expected(masses, value, match):
    with pytest.raises(PlanInputError, match=match):
        effort.normalised(masses, value)


def test_the_views_of_a_limit(masses):
    lim = (2.0, 0.5)
    np.testing.assert_array_equal(effort.bounds(masses, lim), [2.0, 0.5])
    np.testing.assert_array_equal(effort.bounds(masses, 0.7), [0.7, 0.7])
    assert np.isinf(effort.bounds(masses, None)).all()
    assert (effort.reference(lim), effort.tightest(lim), effort.reference(0.7)) == (2.0, 0.5, 0.7)
    np.testing.assert_array_equal(effort.shares(masses, lim), [1.0, 0.25])
    assert effort.scaled(masses, lim, 4.0) == (4.0, 1.0) and effort.scaled(masses, None, 4.0) is None
    assert effort.tighter(masses, lim, 1.0) == (1.0, 0.5) and effort.tighter(masses, None, lim) == lim
    assert effort.tighter(masses, (2.0, 0.5), (0.5, 2.0)) == 0.5
    assert (effort.text(masses, lim), effort.text(masses, 0.7), effort.text(masses, None)) == ("u1 2, u2 0.5",
                                                                                               "0.7", "none")
    np.testing.assert_array_equal(effort.controls(masses, lim, 1e-4), [2.0, 0.5, 1e-4])
    np.testing.assert_array_equal(effort.controls(masses, None, 1e-4), [1.0, 1.0, 1e-4])


def _saturated_move(d, T, g):
    """The minimum-effort rest-to-rest input of x'' = u over ``d`` in ``T`` with ``|u| <= g``: by symmetry
    ``u(t) = sat_g(k (T/2 - t))``, with ``k`` such that ``d = 2 int_0^{T/2} s sat_g(k s) ds`` (closed form below
    the bound, ``k = 12 d / T^3``)."""
    assert d < g * T ** 2 / 4, "no move within the bound"

    def covered(k):
        return 2 * quad(lambda s: s * np.clip(k * s, -g, g), 0, T / 2, points=[min(g / k, T / 2)])[0] - d

    k0 = 12 * d / T ** 3
    k = k0 if k0 * T / 2 <= g else brentq(covered, k0, 1e6 * k0, xtol=1e-14, rtol=1e-14)
    return lambda t: np.clip(k * (T / 2 - t), -g, g)


@pytest.mark.parametrize("limit, T, saturated", [
    ((2.0, 0.5), 2.2, (False, True)),  # u2 at its own bound, u1 free below its larger one
    ((1.0, 0.6), 2.2, (True, True)),   # both at their own bounds
    (0.5, 3.0, (True, False)),         # one bound for both
    ((0.5, 2.0), 3.0, (True, False)),
])
def test_each_input_saturates_at_its_own_bound_in_the_indirect_method(masses, limit, T, saturated):
    res = plan(PlanRequest(masses, np.zeros(4), MOVE, T, (), limit))
    assert res.success, res.message
    t = np.linspace(0.0, T, 2001)
    u = res.inputs(t)
    for i, g in enumerate(effort.bounds(masses, limit)):
        oracle = _saturated_move(MOVE[i], T, g)(t)
        np.testing.assert_allclose(u[:, i], oracle, atol=1e-5 * g)  # measured: 6e-7 of g
        assert (np.abs(oracle).max() >= g - 1e-12) == saturated[i]
    assert res.effort_limit == effort.normalised(masses, limit)


@pytest.mark.parametrize("limit", [(2.0, 0.5), 0.5, (0.5, 2.0)])
def test_the_shortest_move_is_the_slower_axis_at_its_own_bound(masses, limit):
    g = effort.bounds(masses, limit)
    expected = max(2 * math.sqrt(MOVE[i] / g[i]) for i in range(2))
    res = plan(PlanRequest(masses, np.zeros(4), MOVE, "auto", (), limit))
    assert res.success, res.message
    assert res.duration == pytest.approx(expected, abs=2e-3)
    peaks = np.abs(res.inputs(np.linspace(0.0, res.duration, 4001))).max(axis=0)
    assert np.all(peaks <= g * (1 + 1e-6))


@pytest.mark.parametrize("T", [2.2, 3.0])
def test_the_linear_least_peak_program_weighs_each_input_by_its_share(masses, T):
    """Least peak with shares (1, 0.25): the smallest s with |u1| <= s, |u2| <= s / 4, i.e. the larger of
    the two axes' bang-bang needs 4 d_i / T^2 over their shares (piecewise-linear inputs: a little above)."""
    from robust_planner.methods.duration import least_peak_input
    from robust_planner.methods.request import check

    req = check(PlanRequest(masses, np.zeros(4), MOVE, T, (), (2.0, 0.5)))
    expected = max(4 * MOVE[0] / T ** 2 / 1.0, 4 * MOVE[1] / T ** 2 / 0.25)
    assert least_peak_input(req, T).need == pytest.approx(expected, rel=2e-2)


def test_the_direct_method_under_a_state_limit_bounds_each_input_by_its_joints_max_effort(masses):
    limits = parse_joint_limits(masses, ["a", "b"], {
        "a": {"has_velocity_limits": True, "max_velocity": 10.0, "has_effort_limits": True, "max_effort": 2.0},
        "b": {"has_effort_limits": True, "max_effort": 0.5}})
    T = 2.2
    res = plan(PlanRequest(masses, np.zeros(4), MOVE, T, (), limits.effort_limit(None), None, limits))
    assert res.success, res.message
    assert res.effort_limit == (2.0, 0.5)
    t = np.linspace(0.0, T, 2001)
    u = res.inputs(t)
    assert np.all(np.abs(u).max(axis=0) <= np.array([2.0, 0.5]) * (1 + 1e-6))
    for i, g in enumerate((2.0, 0.5)):
        np.testing.assert_allclose(u[:, i], _saturated_move(MOVE[i], T, g)(t), atol=2e-2 * g)
    use = {x.label: x for x in res.limit_use}
    assert use["u1 effort"].bound == "|u1| <= 2" and use["u2 effort"].bound == "|u2| <= 0.5"
    assert use["u2 effort"].use == pytest.approx(1.0, abs=1e-3) and use["u1 effort"].use < 0.7
