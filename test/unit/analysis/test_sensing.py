"""The plant's sensor model: encoder quantisation, Gaussian noise, a measurement delay."""
import math

import numpy as np
import pytest

from robust_planner.analysis.sensing import Sensor


@pytest.mark.parametrize("unit, counts, step", [("rad", 4096, 2 * math.pi / 4096), ("m", 1000, 1e-3)])
def test_positions_are_quantised_to_the_encoder(unit, counts, step):
    s = Sensor([unit], counts)
    q, v = s.measure(0.0, np.array([0.12345678]), np.array([0.5]))
    assert q[0] == pytest.approx(round(0.12345678 / step) * step, abs=1e-15) and abs(q[0] - 0.12345678) <= step / 2
    assert v[0] == 0.5  # velocities are not quantised


def test_without_counts_noise_or_delay_the_state_is_reported_as_it_is():
    q, v = Sensor(["rad", "rad"]).measure(1.0, np.array([0.1, -0.2]), np.array([0.3, 0.4]))
    assert q.tolist() == [0.1, -0.2] and v.tolist() == [0.3, 0.4]


def test_the_noise_has_its_standard_deviation_and_is_reproducible():
    a, b = Sensor(["rad"], position_noise=1e-3, velocity_noise=1e-2, seed=5), Sensor(["rad"], 0, 1e-3, 1e-2, seed=5)
    qa = np.array([a.measure(0.0, np.zeros(1), np.zeros(1))[0][0] for _ in range(4000)])
    qb = np.array([b.measure(0.0, np.zeros(1), np.zeros(1))[0][0] for _ in range(4000)])
    assert np.array_equal(qa, qb)
    assert np.std(qa) == pytest.approx(1e-3, rel=0.05) and abs(np.mean(qa)) < 1e-4


def test_a_delayed_sensor_shows_the_state_of_delay_seconds_ago():
    s = Sensor(["rad"], delay=6 / 128)
    for k in range(129):  # q(t) = t, recorded every 1/128 s (times exact in binary)
        t = k / 128
        s.record(t, np.array([t]), np.array([1.0]))
    q, _ = s.measure(1.0, np.array([1.0]), np.array([1.0]))
    assert q[0] == 122 / 128
    early = Sensor(["rad"], delay=0.5)
    early.record(0.0, np.array([7.0]), np.array([0.0]))
    assert early.measure(0.1, np.array([9.0]), np.array([0.0]))[0][0] == 7.0  # the oldest while the history is short
