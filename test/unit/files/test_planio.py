"""PLAN.json and CSV: round trips against the plan itself, and refusals of malformed plan files."""
import csv
import io
import json

import numpy as np
import pytest

from robust_planner.files.config import load_config
from robust_planner.errors import PlanFileError
from robust_planner.files.planio import csv_text, plan_to_dict, profile_from_dict, read_plan
from robust_planner.dynamics.profile import sample
from robust_planner.files.resources import config_file


@pytest.fixture(scope="module")
def res():
    return load_config(config_file("flexible_joint.yaml")).with_(robust_parameters="k", duration=3.75).plan()


def test_plan_json_round_trip_reproduces_the_plan(res, tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps(plan_to_dict(res)))
    prof = read_plan(path)
    assert prof.duration == res.duration and prof.parameters == res.parameters
    t = np.linspace(0, res.duration, 57)
    np.testing.assert_allclose(prof.x(t), res.states(t), rtol=1e-6, atol=1e-9)  # oracle: the solution itself
    d = plan_to_dict(res)
    assert d["robust_parameters"] == ["k"] and d["success"] and d["warnings"] == []


@pytest.mark.parametrize("change, match", [
    (lambda d: {"hello": 1}, "not a robust_planner plan"),
    (lambda d: {**d, "success": False, "message": "no"}, r"the plan failed \(no\)"),
    (lambda d: {**d, "states": d["states"][:-1]}, "(inconsistent shapes|malformed plan file)"),
    (lambda d: {**d, "duration": 1e6}, "beyond the caps"),
    (lambda d: {**d, "parameters": [1, 2]}, "malformed plan file"),
    (lambda d: {**d, "t": [float("nan")] + d["t"][1:]}, "(non-finite|malformed plan file)"),
])
def test_malformed_plans_are_refused_naming_the_file(res, change, match):
    with pytest.raises(PlanFileError, match=f"^x.json: .*{match}"):
        profile_from_dict(change(plan_to_dict(res)), "x.json")


def test_csv_holds_the_samples(res):
    s = sample(res.profile(), 0.01, ["motor", "link"])
    rows = list(csv.reader(io.StringIO(csv_text(s, actuated=[True, False]))))
    assert rows[0][0] == "t" and all("link" not in h for h in rows[0]) and len(rows) == 1 + s.t.size
    np.testing.assert_allclose([float(r[0]) for r in rows[1:]], s.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose([float(r[1]) for r in rows[1:]], s.positions[:, 0], rtol=1e-9, atol=1e-12)


@pytest.fixture(scope="module")
def bang():
    """The minimum-time plan (robust k, |u| <= 2.5): a bang-bang input, its knots in the plan file."""
    cfg = load_config(config_file("flexible_joint.yaml")).with_(robust_parameters="k", duration="auto",
                                                                effort_limit=2.5)
    return cfg.plan()


def test_a_bang_bang_plan_file_reproduces_its_input_and_its_end(bang, tmp_path):
    """The file's knots give the input exactly (jumps included); the offline evaluation of the file
    (restarted at the switches) ends where the plan does, to the plan's own validation."""
    from robust_planner.methods.evaluation import residual

    assert bang.trajectory is not None and bang.success
    path = tmp_path / "p.json"
    path.write_text(json.dumps(plan_to_dict(bang)))
    prof = read_plan(path)
    assert len(prof.breakpoints) == bang.mesh_size - 1
    t = np.linspace(0.0, bang.duration, 20001)
    np.testing.assert_array_equal(prof.u_many(t), bang.inputs(t))
    r = residual(prof)
    assert r.end_error <= 1e-6 and r.residual_energy <= 1e-12, r.end_error
    # the 1 ms samples alone (what a reader without the knots has) miss the goal by far more
    d = plan_to_dict(bang)
    d.pop("input_knots")
    assert residual(profile_from_dict(d)).end_error > 1e-4


@pytest.mark.parametrize("knots, match", [
    ({"t": [0.0, 1.0]}, "input_knots must be"),
    ("no", "input_knots must be"),
    ({"t": [0.0], "u": [[1.0]]}, "K >= 2 times"),
    ({"t": [0.0, 1.0, 2.0], "u": [[1.0], [1.0]]}, "K >= 2 times"),
    ({"t": [0.0, float("nan"), None], "u": [[1.0], [1.0], [1.0]]}, "non-finite|malformed"),
    ({"t": [0.0, 2.0, 1.0], "u": [[1.0], [1.0], [1.0]]}, "not non-decreasing"),
    ({"t": [0.5, 1.0, 9.0], "u": [[1.0], [1.0], [1.0]]}, "rise from 0 to the duration"),
    ({"t": [0.0, 1.0], "u": [[1.0, 2.0], [1.0]]}, "malformed plan file"),
])
def test_malformed_input_knots_are_refused(bang, knots, match):
    d = plan_to_dict(bang)
    d["input_knots"] = knots
    with pytest.raises(PlanFileError, match=f"^x.json: .*({match})"):
        profile_from_dict(d, "x.json")
