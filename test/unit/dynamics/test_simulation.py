"""The independent integrator of every validation, against closed forms."""
import numpy as np
import pytest

from robust_planner.dynamics.simulation import input_segments, simulate_input


def _double_integrator(z, u, p):
    return np.array([z[1], p[0] * u[0]])


@pytest.mark.parametrize("a, T", [(1.0, 2.0), (-0.3, 5.0), (2.5, 0.4)])
def test_a_constant_input_gives_the_parabola(a, T):
    z, t, x = simulate_input(_double_integrator, np.array([0.1, -0.2]), lambda t: np.array([a]), np.array([1.0]),
                             (0.0, T), t_eval=np.linspace(0.0, T, 5))
    np.testing.assert_allclose(z, [0.1 - 0.2 * T + a * T**2 / 2, -0.2 + a * T], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(x[0], 0.1 - 0.2 * t + a * t**2 / 2, rtol=1e-10, atol=1e-12)


def test_a_jump_at_a_breakpoint_is_taken_from_the_correct_side():
    # bang-bang: +1 on [0, 1), -1 on [1, 2]: from rest to x = 1 at rest (an input read at the jump itself
    # from the wrong side would shift the switch)
    def u(t):
        return np.array([1.0 if t < 1.0 else -1.0])

    z, t, x = simulate_input(_double_integrator, np.zeros(2), u, np.array([1.0]), (0.0, 2.0),
                             t_eval=np.array([0.0, 0.5, 1.0, 1.5, 2.0]), breakpoints=[1.0])
    np.testing.assert_allclose(z, [1.0, 0.0], atol=1e-12)
    assert t.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]  # every sample once, the breakpoint's too
    np.testing.assert_allclose(x[0], [0.0, 0.125, 0.5, 0.875, 1.0], atol=1e-12)


@pytest.mark.parametrize("span, breaks, want", [
    ((0.0, 2.0), (), [(0.0, 2.0, 0.0, 2.0)]),
    ((0.0, 2.0), (3.0, -1.0, 0.0, 2.0), [(0.0, 2.0, 0.0, 2.0)]),  # outside or at the ends: no split
])
def test_segments_without_inner_breakpoints_are_the_span(span, breaks, want):
    assert input_segments(span, breaks) == want


def test_segments_read_the_input_inside_each_piece():
    (a0, b0, lo0, hi0), (a1, b1, lo1, hi1) = input_segments((0.0, 2.0), [1.0])
    assert (a0, b0, a1, b1) == (0.0, 1.0, 1.0, 2.0)
    assert 0.0 < lo0 < 1e-8 and 1.0 - 1e-8 < hi0 < 1.0 and 1.0 < lo1 < 1.0 + 1e-8 and 2.0 - 1e-8 < hi1 < 2.0
