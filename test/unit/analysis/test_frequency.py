"""robust_planner.analysis.frequency: the residual vibration's frequency and damping, against closed forms."""
import math
import re

import numpy as np
import pytest

from robust_planner.analysis.frequency import map_to_parameter, mode_frequencies, residual_modes
from robust_planner.models import get_model
from robust_planner.analysis.report import RecordedMove


def _ringing(f_hz, zeta, t_end=10.0, rate=100.0, noise=1e-4, seed=0, drift=0.0):
    """A move that ends at t = 1 s, then rings at f_hz with damping ratio zeta (and noise), on a line of slope
    ``drift`` (rad/s) from then on."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 1.0 + t_end, 1.0 / rate)
    wn = 2 * math.pi * f_hz
    wd = wn * math.sqrt(1 - zeta**2)
    tt = np.clip(t - 1.0, 0.0, None)
    q = 0.01 * np.exp(-zeta * wn * tt) * np.cos(wd * tt) + drift * tt + rng.normal(0, noise, t.size)
    mv = RecordedMove(1, "nominal", 0, ["motor"], np.array([0.0, 1.0]), np.zeros((2, 1)), np.zeros(0))
    mv.measured = {"t": t, "names": ["link"], "positions": q[:, None], "velocities": np.zeros((t.size, 1))}
    mv.start = 0.0
    return mv


@pytest.mark.parametrize("f, zeta", [(0.225, 0.0), (0.5, 0.02), (1.3, 0.1)])
def test_frequency_and_damping_of_a_known_ringing(f, zeta):
    (mode,) = residual_modes(_ringing(f, zeta), 10.0)
    assert mode.frequency == pytest.approx(f, rel=5e-3)
    assert mode.damping == pytest.approx(zeta, abs=5e-3)
    assert "damped-sinusoid" in mode.method


@pytest.mark.parametrize("f, zeta, drift", [
    (0.184, 0.0, -3e-4),  # the demo's link: its common angle drifting under an undamped ringing (14 s)
    (0.5, 0.02, 1e-3),
])
def test_a_drift_under_the_ringing_is_not_read_as_damping(f, zeta, drift):
    """Without the line in the fit, the demo's link read a damping ratio of -0.019 and was refused as growing."""
    (mode,) = residual_modes(_ringing(f, zeta, t_end=14.0, drift=drift), 14.0)
    assert "damped-sinusoid" in mode.method, mode.method
    assert mode.frequency == pytest.approx(f, rel=5e-3)
    assert mode.damping == pytest.approx(zeta, abs=2e-3)


def test_the_flexible_joint_mode_is_the_closed_form():
    """Torque mode: w = sqrt(k (1/J1 + 1/J2)); the mapping inverts it."""
    m = get_model("flexible_joint")
    params = {"J1": 1.0, "J2": 1.0, "k": 1.3}
    (f,) = mode_frequencies(m, params, np.zeros(4), None)
    assert f == pytest.approx(math.sqrt(1.3 * 2) / (2 * math.pi), rel=1e-9)
    mv = _ringing(f, 0.0)
    mv.plant_report = {"mode": "torque"}
    mv.measured["positions"] = np.hstack([mv.measured["positions"], mv.measured["positions"]])
    mv.measured["names"] = ["motor", "link"]
    assert map_to_parameter(m, mv, "k", {"J1": 1.0, "J2": 1.0, "k": 1.0}, f) == pytest.approx(1.3, rel=1e-6)


def test_position_mode_closes_the_loop():
    """With the motor held by a stiff loop the link swings on the spring alone: w -> sqrt(k / J2)."""
    m = get_model("flexible_joint")
    (f,) = mode_frequencies(m, {"J1": 1.0, "J2": 1.0, "k": 1.3}, np.zeros(4), (1e7, 1e5))
    assert f == pytest.approx(math.sqrt(1.3) / (2 * math.pi), rel=1e-3)


@pytest.mark.parametrize("f, window", [(0.18, 4.0), (0.3, 4.0)])
def test_less_than_one_and_a_half_periods_gives_no_estimate(f, window):
    """The demo's case: 4 s of a 0.18 Hz ringing (0.7 periods) once fitted to 0.1796 Hz with a negative damping."""
    (mode,) = residual_modes(_ringing(f, 0.0, t_end=window), window)
    assert math.isnan(mode.frequency) and math.isnan(mode.damping)
    assert re.search(r"no frequency estimate: the 4\.0 s of free vibration hold \d\.\d\d periods of [\d.]+ Hz "
                     r"\(at least 1\.5 needed\)", mode.method), mode.method


def test_one_and_a_half_periods_are_enough():
    (mode,) = residual_modes(_ringing(0.4, 0.0, t_end=4.0), 4.0)  # 1.6 periods
    assert mode.frequency == pytest.approx(0.4, rel=1e-2)
