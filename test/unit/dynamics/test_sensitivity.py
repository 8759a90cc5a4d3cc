"""Sensitivity augmentation against finite differences of simulated end states."""
import numpy as np
import pytest
import sympy as sp

from robust_planner.errors import ModelError
from robust_planner.dynamics.pmp import derive
from robust_planner.dynamics.sensitivity import augment
from robust_planner.dynamics.simulation import simulate_input


def test_flexible_joint_sensitivity_equations_derived_correctly(fj):
    """Corrected eq. 33: the k-derivative of the spring torque is linear in S."""
    aug = augment(fj, ["k"])
    q1, q2, w1, w2 = fj.states
    J1, J2, k = fj.params
    Sq1, Sq2 = sp.Symbol("S_q1_k", real=True), sp.Symbol("S_q2_k", real=True)
    dq, dS = q2 - q1, Sq2 - Sq1
    expected = (dq + dq**3 + k * (1 + 3 * dq**2) * dS) / J1
    assert sp.simplify(aug.F[6] - expected) == 0
    assert aug.N == 8 and aug.z_names[4] == "d(q1)/d(k)"


def test_repeated_robust_parameter_rejected(fj):
    with pytest.raises(ModelError, match="robust terms repeat 'k'"):
        augment(fj, ["k", "k"])


def _u(t):
    return np.array([2.0 * np.sin(2.0 * t) + 0.5 * np.cos(5.0 * t)])


@pytest.mark.parametrize(
    "model_name, x0, robust",
    [
        ("mass_spring", [1.0, 0.0], ["k", "m"]),
        ("flexible_joint", [0.1, 0.1, 0.0, 0.0], ["k", "J1", "J2"]),
        ("flexible_joint_position", [0.3, 0.2, 0.1, 0.0], ["k", "J2"]),
    ],
)
def test_sensitivities_match_central_differences(model_name, x0, robust):
    """S(tf) = dx(tf)/dp for an arbitrary input: rtol 1e-5 against finite differences."""
    from robust_planner.models import get_model

    model = get_model(model_name)
    system = derive(model, robust)
    nominal = derive(model, ())
    p = np.array(model.nominal, dtype=float) * np.linspace(0.9, 1.2, len(model.nominal))
    n, tf = model.n, 2.5
    z0 = np.concatenate([x0, np.zeros(n * len(robust))])
    z_end, _, _ = simulate_input(system.F, z0, _u, p, (0.0, tf))
    for j, name in enumerate(robust):
        i = model.param_names.index(name)
        h = 1e-5 * p[i]
        pp, pm = p.copy(), p.copy()
        pp[i] += h
        pm[i] -= h
        xp, _, _ = simulate_input(nominal.F, np.array(x0), _u, pp, (0.0, tf))
        xm, _, _ = simulate_input(nominal.F, np.array(x0), _u, pm, (0.0, tf))
        fd = (xp - xm) / (2 * h)
        S = z_end[n * (1 + j): n * (2 + j)]
        np.testing.assert_allclose(S, fd, rtol=1e-5, atol=1e-8 * np.max(np.abs(fd)))


@pytest.mark.parametrize("model_name, x0, name", [
    ("mass_spring", [1.0, 0.0], "k"),
    ("flexible_joint", [0.1, 0.1, 0.0, 0.0], "k"),
    ("flexible_joint", [0.1, 0.1, 0.0, 0.0], "J2"),
    ("flexible_joint_position", [0.3, 0.2, 0.1, 0.0], "k"),
])
def test_second_order_sensitivities_match_second_differences(model_name, x0, name):
    """S2(tf) = d2x(tf)/dp2: rtol 1e-4 against (x(p+h) - 2 x(p) + x(p-h)) / h^2 of simulated end states."""
    from robust_planner.models import get_model

    model = get_model(model_name)
    system = derive(model, [f"{name}^2"])
    nominal = derive(model, ())
    assert [b.term.label for b in system.aug.blocks] == [name, f"{name}^2"]
    p = np.array(model.nominal, dtype=float) * np.linspace(0.9, 1.2, len(model.nominal))
    n, tf = model.n, 2.5
    z_end, _, _ = simulate_input(system.F, system.aug.initial(np.array(x0)), _u, p, (0.0, tf))
    i = model.param_names.index(name)
    h = 2e-3 * p[i]
    ends = []
    for dp in (h, 0.0, -h):
        pp = p.copy()
        pp[i] += dp
        ends.append(simulate_input(nominal.F, np.array(x0), _u, pp, (0.0, tf))[0])
    fd2 = (ends[0] - 2 * ends[1] + ends[2]) / h**2
    S2 = z_end[2 * n:3 * n]
    np.testing.assert_allclose(S2, fd2, rtol=1e-4, atol=1e-4 * np.max(np.abs(fd2)))


def test_plant_copy_follows_the_plant_with_its_parameter(fj):
    """A term k@0.7 adds a copy of the plant with k = 0.7 driven by the same input."""
    system = derive(fj, ["k@0.7"])
    nominal = derive(fj, ())
    x0 = np.array([0.1, 0.1, 0.0, 0.0])
    z_end, _, _ = simulate_input(system.F, system.aug.initial(x0), _u, np.array([1.0, 1.0, 1.0]), (0.0, 2.5))
    copy_end, _, _ = simulate_input(nominal.F, x0, _u, np.array([1.0, 1.0, 0.7]), (0.0, 2.5))
    np.testing.assert_allclose(z_end[4:], copy_end, rtol=1e-9, atol=1e-12)
    assert system.aug.z_names[4] == "q1[k=0.7]"


@pytest.mark.parametrize("terms, match", [
    (["k^3"], "must be NAME, NAME\\^2, NAME@VALUE, NAME=LO:HI or exact"),
    (["k@"], "must be NAME, NAME\\^2, NAME@VALUE, NAME=LO:HI or exact"),
    (["k@abc"], "'abc' is not a number"),
    (["k@-1"], "finite and > 0"),
    (["c^2"], "has no parameter 'c'"),
    (["k^2", "k^2"], "repeat 'k\\^2'"),
])
def test_bad_terms(fj, terms, match):
    with pytest.raises(ModelError, match=match):
        augment(fj, terms)


def test_second_order_implies_first_order(fj):
    aug = augment(fj, ["k^2", "k@1.3"])
    assert [b.term.label for b in aug.blocks] == ["k", "k^2", "k@1.3"] and aug.N == 16
