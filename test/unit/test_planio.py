"""PLAN.json and CSV: round trips against the plan itself, and refusals of malformed plan files."""
import csv
import io
import json

import numpy as np
import pytest

from robust_planner.config import load_config
from robust_planner.errors import PlanFileError
from robust_planner.planio import csv_text, plan_to_dict, profile_from_dict, read_plan
from robust_planner.profile import sample
from robust_planner.resources import config_file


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
