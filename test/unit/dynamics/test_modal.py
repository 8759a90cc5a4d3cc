"""The linearised plant's modes (modal.py): closed forms, an independent eigenproblem, rigid bodies."""
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from robust_planner.dynamics import modal as M
from robust_planner.files.config import load_config
from robust_planner.errors import PlanInputError

ROOT = Path(__file__).resolve().parents[3]
BELT = load_config(ROOT / "test" / "models" / "belt_drive.yaml").model  # m1 0.5, m2 1.5, k 40, c 0.2
BELT_GOAL = [0.2, 0.2, 0.0, 0.0]


@pytest.mark.parametrize("c", [0.2, 0.0, 3.0])
@pytest.mark.parametrize("mode", ["torque", "position"])
def test_a_damped_belt_drives_mode_is_its_closed_form(c, mode):
    """Torque: the stretch's mode, reduced mass mu; position: the motor imposed, the load on the belt."""
    p = {**BELT.parameter_values(), "c": c}
    mass = p["m1"] * p["m2"] / (p["m1"] + p["m2"]) if mode == "torque" else p["m2"]
    found = M.modes(BELT, BELT_GOAL, p, mode)
    assert len(found) == 1  # the free motion's double zero eigenvalue is no mode, however it rounds
    assert found[0].omega == pytest.approx(math.sqrt(p["k"] / mass), rel=1e-12)
    assert found[0].zeta == pytest.approx(c / (2 * math.sqrt(p["k"] * mass)), rel=1e-10, abs=1e-14)
    assert found[0].damped == pytest.approx(found[0].omega * math.sqrt(1 - found[0].zeta**2), rel=1e-15)


def test_overdamped_belt_has_no_mode():
    p = {**BELT.parameter_values(), "c": 40.0}  # zeta = 40 / (2 sqrt(40 * 0.375)) > 1
    with pytest.raises(PlanInputError, match="belt_drive has no oscillatory mode in torque mode"):
        M.modes(BELT, BELT_GOAL, p, "torque")


def _crane_oracle(p: dict[str, float], imposed: bool) -> np.ndarray:
    """Natural frequencies of the double-pendulum crane from its own linearised mass and gravity matrices."""
    M_, m1, m2, L1, L2, g = (p[n] for n in ("M", "m1", "m2", "L1", "L2", "g"))
    mass = np.array([[M_ + m1 + m2, (m1 + m2) * L1, m2 * L2],
                     [(m1 + m2) * L1, (m1 + m2) * L1**2, m2 * L1 * L2],
                     [m2 * L2, m2 * L1 * L2, m2 * L2**2]])
    stiff = np.diag([0.0, (m1 + m2) * g * L1, m2 * g * L2])
    if imposed:  # the cart follows its command: only the angles move
        mass, stiff = mass[1:, 1:], stiff[1:, 1:]
    w2 = sla.eigh(stiff, mass, eigvals_only=True)
    return np.sqrt(np.sort(w2[w2 > 1e-9]))


@pytest.mark.parametrize("mode", ["torque", "position"])
@pytest.mark.parametrize("L2", [0.5, 0.2, 2.0])
@pytest.mark.slow
def test_the_double_pendulum_crane_has_two_modes(mode, L2):
    cfg = load_config(ROOT / "examples" / "double_pendulum_crane.yaml")
    p = {**cfg.model.parameter_values(), "L2": L2}
    found = M.modes(cfg.model, [1.0, 0, 0, 0, 0, 0], p, mode)
    np.testing.assert_allclose([m.omega for m in found], _crane_oracle(p, mode == "position"), rtol=1e-10)
    assert all(m.zeta == 0.0 for m in found)


@pytest.mark.parametrize("slow", [1e-1, 1e-3, 1e-5])
def test_rigid_bodies_are_removed_and_slow_modes_kept(slow):
    """Two free bodies (two Jordan chains at 0), a fast mode at 100 rad/s and a slow one, mixed by a rotation."""
    blocks = [np.array([[0.0, 1.0], [0.0, 0.0]])] * 2 + [np.array([[0.0, 1.0], [-w**2, -0.02 * w]])
                                                           for w in (100.0, 100.0 * slow)]
    A = sla.block_diag(*blocks)
    Q, _ = np.linalg.qr(np.random.default_rng(3).normal(size=(8, 8)))
    lam = M.flexible_eigenvalues(Q @ A @ Q.T)
    assert lam.size == 4
    np.testing.assert_allclose(np.sort(np.abs(lam)), [100 * slow] * 2 + [100.0] * 2, rtol=1e-6)


@pytest.mark.slow
def test_natural_frequency_is_the_slowest_mode():
    from robust_planner.analysis import compare as C
    cfg = load_config(ROOT / "examples" / "double_pendulum_crane.yaml")
    p = cfg.model.parameter_values()
    assert C.natural_frequency(cfg.model, [1.0, 0, 0, 0, 0, 0], p, "torque") == pytest.approx(
        _crane_oracle(p, False)[0], rel=1e-10)


def test_mode_samples_follow_the_parameter():
    p = BELT.parameter_values()
    samples = M.mode_samples(BELT, BELT_GOAL, p, "torque", ("k", 30.0, 50.0), 5)
    assert len(samples) == 1 and len(samples[0]) == 5
    np.testing.assert_allclose([m.omega for m in samples[0]], np.sqrt(np.linspace(30, 50, 5) / 0.375), rtol=1e-12)


def test_a_non_finite_linearisation_is_refused():
    with pytest.raises(PlanInputError, match="non-finite"):
        M.flexible_eigenvalues(np.array([[0.0, 1.0], [math.nan, 0.0]]))
