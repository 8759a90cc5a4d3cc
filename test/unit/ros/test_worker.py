"""The planner node's solve, in process (no DDS, no solve process): parameters in, a sampled plan or the
reason out; the wire format of the solve process."""
import io

import numpy as np
import pytest

from robust_planner.files.config import load_config
from robust_planner.files.resources import config_file
from robust_planner.ros.worker import _recv, _send, solve


def _parameters(**changes):
    return {**load_config(config_file("flexible_joint.yaml")).as_parameters(), **changes}


def test_a_solve_gives_the_sampled_plan_and_the_holding_effort():
    out = solve(_parameters(duration="3.75", robust_parameters="k", effort_limit=2.5), None)
    assert out.success and out.message == "" and out.robust_terms == ("k",) and out.duration == 3.75
    s = out.samples
    assert s.t[0] == 0.0 and s.t[-1] == pytest.approx(3.75) and np.all(np.abs(s.effort) <= 2.5 * (1 + 1e-6))
    np.testing.assert_allclose(s.positions[-1], out.goal[:2], atol=1e-6)  # the motor and link end at the goal
    assert out.holding == pytest.approx([0.0], abs=1e-12)  # a relaxed spring needs no holding torque


def test_a_failed_plan_is_an_outcome_with_its_reason():
    out = solve(_parameters(duration="0.5", robust_parameters="k", effort_limit=0.05), None)
    assert not out.success and "effort limit" in out.message and out.samples is None


def test_a_measured_start_is_planned_from():
    out = solve(_parameters(duration="3.0"), [0.05, 0.05, 0.0, 0.0])
    assert out.success and out.samples.positions[0].tolist() == pytest.approx([0.05, 0.05])


@pytest.mark.parametrize("obj", [("params", [1.0, 2.0]), {"a": "b" * 1000}, None])
def test_the_wire_round_trips_a_message(obj):
    buf = io.BytesIO()
    _send(buf, obj)
    buf.seek(0)
    assert _recv(buf) == obj


def test_a_cut_message_is_the_end_of_the_stream():
    buf = io.BytesIO()
    _send(buf, "x" * 100)
    data = buf.getvalue()
    with pytest.raises(EOFError):
        _recv(io.BytesIO(data[:-10]))
