"""compare's findings: the insensitivity ranges and the plain-words verdict of every command."""
import numpy as np
import pytest

from robust_planner.analysis import compare as C
from robust_planner.analysis.compare import findings as CF


def _metric(name, ins, energy=1e-4, values=(0.8, 1.0, 1.2)):
    n = len(values)
    return C.CommandMetrics(name, "torque", 3.0, 2.5, 1.0, list(values), [energy] * n, [0.0] * n, [0.0] * n,
                            energy, values[-1], 0.01, ins)


@pytest.mark.parametrize("level, expected", [
    ([9, 1, 1, 1, 9], (0.5, 3.5)),                          # crossings interpolated half way
    ([1, 1, 1, 1, 1], (0.0, 4.0)),                          # whole range
    ([9, 9, 9, 1, 1], None),                                # centre not below the threshold
])
def test_insensitivity_range(level, expected):
    got = CF._insensitive(np.arange(5.0), np.array(level, dtype=float), 5.0, 2.0)
    assert got == (pytest.approx(expected) if expected else None)


@pytest.mark.parametrize("ins_torque, ins_position, verdict", [
    ((0.7, 1.3), (0.9, 1.1), "robust in torque mode but NOT in position mode"),
    ((0.9, 1.1), (0.75, 1.25), "robust in position mode but NOT in torque mode"),
    ((0.8, 1.2), (0.5, 1.5), "robust in both modes"),
    (None, (0.9, 1.1), "robust in neither mode"),
])
def test_findings_say_plainly_where_a_plan_is_robust(ins_torque, ins_position, verdict):
    comps = [C.Comparison("fj", "k", 1.0, mode, "equal peak", 2.5,
                          [_metric("nominal", None, 1e-2), _metric("robust k", ins), _metric("ZVD", ins, 5e-5)])
             for mode, ins in (("torque", ins_torque), ("position", ins_position))]
    found = C.statements(comps)
    assert any(f.startswith(f"equal peak: robust k (3.000 s) is {verdict} over k in [0.8, 1.2]:")
               for f in found), found
    assert any("robust k loses to ZVD by 2.00x in worst-case residual energy over k in [0.8, 1.2]" in f
               for f in found), found


@pytest.mark.parametrize("values, ins, verdict", [
    ((0.8, 1.0, 1.2), (0.75, 1.25), "is robust over k in [0.8, 1.2]"),
    ((0.5, 1.0, 1.5), (0.75, 1.25), "is NOT robust over k in [0.5, 1.5]"),   # the requested range decides
    ((0.9, 1.0, 1.1), None, "is NOT robust over k in [0.9, 1.1]"),
])
def test_one_mode_still_gives_every_command_a_verdict_over_the_requested_range(values, ins, verdict):
    comps = [C.Comparison("fj", "k", 1.0, "torque", "equal duration", 3.0,
                          [_metric(n, ins, values=values) for n in ("nominal", "robust k", "ZV", "ZVD", "EI")])]
    found = C.statements(comps)
    for name in ("nominal", "robust k", "ZV", "ZVD", "EI"):
        assert any(f.startswith(f"equal duration, torque mode: {name} (3.000 s) {verdict}") for f in found), found
    assert not any("30 %" in f for f in found)

