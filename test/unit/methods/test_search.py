"""The one duration search: a monotone test with a known threshold is the oracle."""
import math

import pytest

from robust_planner.methods.search import Bracket, shortest, step_up


@pytest.mark.parametrize("threshold, hi, lo", [
    (3.5107, 1.0, None),    # grow from below, then bisect
    (0.0173, 4.0, None),    # halve from above
    (5.096, 4.0, 3.9),      # a known failing lower end
    (119.9, 50.0, 10.0),    # near t_max
])
def test_finds_the_threshold_to_the_resolution(threshold, hi, lo):
    calls = []

    def probe(T):
        calls.append(T)
        return T >= threshold, T

    found = shortest(probe, hi, Bracket(1e-3, 120.0, grow=1.5), lo=lo)
    assert threshold <= found.duration <= threshold + 1e-3 and found.value == found.duration
    assert found.probes == len(calls) and found.probes < 60
    assert found.failed_at is None or found.failed_at < threshold


def test_nothing_passes_up_to_t_max():
    found = shortest(lambda T: (False, None), 1.0, Bracket(1e-3, 10.0))
    assert found.duration is None and found.value is None and found.failed_at == 10.0


def test_snap_rounds_every_duration_tried():
    tried = []
    shortest(lambda T: (tried.append(T) or T >= 2.3456789, T), 1.0, Bracket(1e-6, 10.0, snap=lambda T: round(T, 6)))
    assert all(T == round(T, 6) for T in tried)


def test_step_up_until_it_passes():
    T, value, passed = step_up(lambda T: (T >= 1.0035, T), 1.0, 1e-3)
    assert passed and math.isclose(T, 1.004) and value == T
    T, _, passed = step_up(lambda T: (False, T), 1.0, 1e-3, tries=5)
    assert not passed and math.isclose(T, 1.004)


@pytest.mark.parametrize("threshold", [4.5713, 2.0001, 7.9])
def test_an_interpolating_split_finds_the_threshold_in_fewer_probes(threshold):
    """log E(T) linear in T (the worst case of a robust plan falls about exponentially): secant splits."""
    def energy(T):
        return math.exp(-3.0 * (T - threshold))  # crosses 1 at the threshold

    def probe(T):
        return energy(T) <= 1.0, T

    def split(lo, lo_value, hi, hi_value):
        f_lo, f_hi = math.log(energy(lo)), math.log(energy(hi))
        return lo + (hi - lo) * f_lo / (f_lo - f_hi)

    plain = shortest(probe, 1.0, Bracket(5e-3, 20.0, grow=1.25))
    fast = shortest(probe, 1.0, Bracket(5e-3, 20.0, grow=1.25, split=split))
    for found in (plain, fast):
        assert threshold <= found.duration <= threshold + 5e-3
    assert fast.probes < plain.probes


def test_a_split_outside_the_bracket_is_kept_inside():
    found = shortest(lambda T: (T >= 3.0, T), 1.0, Bracket(1e-3, 10.0, split=lambda lo, lv, hi, hv: 1e9))
    assert 3.0 <= found.duration <= 3.001


@pytest.mark.parametrize("lo, v_lo, hi, v_hi, log_time, expected", [
    (1.0, 100.0, 3.0, 1.0, False, 2.0),                 # log(v / 10): +1 and -1 decades, half way
    (1.0, 100.0, 3.0, 0.1, False, 1.0 + 2.0 / 3.0),     # +1 and -2 decades: a third of the way
    (1.0, 1000.0, 4.0, 1.0, True, 4.0 ** (2.0 / 3.0)),  # +2 and -1 decades, two thirds of the way in log T
    (1.0, None, 3.0, 1.0, False, 2.0),                  # no value at lo: the midpoint
    (1.0, 5.0, 3.0, 1.0, False, 2.0),                   # lo does not fail: the midpoint
    (1.0, 100.0, 3.0, 0.0, True, 2.0),                  # no logarithm at hi: the midpoint
])
def test_log_crossing(lo, v_lo, hi, v_hi, log_time, expected):
    from robust_planner.methods.search import log_crossing

    assert log_crossing(lo, v_lo, hi, v_hi, 10.0, log_time=log_time) == pytest.approx(expected, rel=1e-12)
