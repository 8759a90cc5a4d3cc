"""A user's own model file (a gantry crane: neither a flexible joint nor a mass-spring) through every
command: plan with overrides, evaluate, compare, spec mode, and the planner node."""
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli as _run
from robust_planner.cli import main

MODELS = Path(__file__).resolve().parents[1] / "models"
CRANE_PY = MODELS / "gantry_crane.py"
CRANE_YAML = MODELS / "gantry_crane.yaml"


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    """Nominal and robust crane plans, planned from a folder that is not the config's."""
    d = tmp_path_factory.mktemp("crane")
    common = ["--effort-limit", "1.0", "--duration", "4", "--goal", "1,0", "--set", "m=0.6"]
    for name, extra in (("nominal", []), ("robust", ["--robust", "L"])):
        assert main(["plan", str(CRANE_YAML), *common, *extra, "--out", str(d / f"{name}.json"),
                     "--csv", str(d / f"{name}.csv")]) == 0
    return d


def test_plan_with_every_override_records_its_model_file(plans):
    data = json.loads((plans / "robust.json").read_text())
    assert data["model"] == "gantry_crane" and data["robust_parameters"] == ["L"]
    assert data["model_source"] == {"kind": "file", "ref": str(CRANE_PY),
                                    "sha256": hashlib.sha256(CRANE_PY.read_bytes()).hexdigest()}
    assert data["parameters"]["m"] == 0.6 and data["duration"] == 4.0 and data["effort_limit"] == 1.0
    assert data["success"] and data["goal_error"] < 1e-6
    assert np.max(np.abs(data["inputs"])) <= 1.0 + 1e-3
    assert data["goal"][:2] == [1.0, 0.0]
    assert data["robustness_not_imposed"] == [] and data["warnings"] == []


def test_evaluate_needs_the_model_named_and_robust_beats_nominal(plans, capsys, tmp_path):
    worst = {}
    for name in ("nominal", "robust"):
        rc, out, err = _run(capsys, "evaluate", plans / f"{name}.json", "--model", CRANE_PY, "--param", "L",
                            "--range", "0.8:1.2:9", "--out", tmp_path / f"{name}_eval.json")
        assert rc == 0, err
        res = json.loads((tmp_path / f"{name}_eval.json").read_text())["results"]
        worst[name] = max(r["residual_energy"] for r in res)
        nominal_L = next(r for r in res if abs(r["value"] - 1.0) < 1e-12)
        assert nominal_L["residual_energy"] == pytest.approx(0.0, abs=1e-8)  # re-simulation oracle
    assert worst["robust"] < worst["nominal"] / 3


def _copy_with_other_content(tmp_path):
    other = tmp_path / "gantry_crane.py"
    other.write_text(CRANE_PY.read_text() + "\n# edited\n")
    return other


@pytest.mark.parametrize("extra, match", [
    ([], r"comes from .*gantry_crane\.py, which a plan file cannot make run; name it yourself to load it: --model"),
    (["--model", "OTHER"], r"differs from the file the plan was made with \(sha256"),
    (["--model", "MODELS/linear_oscillator_model.py"], r"the plan was made with model 'gantry_crane', but --model"),
    (["--model", CRANE_PY, "--param", "L", "--range", "0:1.2:3"],
     r"--range value of L must be finite and > 0 \(declared so in model 'gantry_crane'\), got 0.0"),
    (["--model", CRANE_PY, "--param", "g", "--range", "-1:1:3"], r"value of g must be finite and > 0"),
])
def test_evaluate_refusals_are_one_line_and_write_nothing(plans, capsys, tmp_path, extra, match):
    extra = [str(_copy_with_other_content(tmp_path)) if e == "OTHER" else
             str(MODELS / e[len("MODELS/"):]) if str(e).startswith("MODELS/") else e for e in extra]
    if "--param" not in extra:
        extra += ["--param", "L", "--range", "0.8:1.2:3"]
    rc, out, err = _run(capsys, "evaluate", plans / "robust.json", *extra, "--out", tmp_path / "e.json")
    assert rc == 2 and err.count("\n") == 1, err
    assert __import__("re").search(match, err), err
    assert not (tmp_path / "e.json").exists()


@pytest.mark.parametrize("argv, match", [
    (["--goal", "1,1"], r"goal_positions cart = 1 m, rope = 1 rad is not a rest state of model 'gantry_crane': "
                        r"no F holds it still: .*rope would accelerate"),
    (["--goal", "1"], r"one position for the 2 joints of model 'gantry_crane' is ambiguous .*cart \[m\], rope \[rad\]"),
    (["--set", "L=0"], r"--set L must be finite and > 0 \(declared so in model 'gantry_crane'\), got 0.0"),
    (["--set", "g=-9.81"], r"--set g must be finite and > 0"),
    (["--robust", "L@-1"], r"the copy's L must be finite and > 0"),
    (["--set", "q=1"], r"model 'gantry_crane' has no parameter 'q'"),
])
def test_plan_refusals_name_the_joints_and_domains(capsys, tmp_path, argv, match):
    rc, out, err = _run(capsys, "plan", CRANE_YAML, *argv, "--out", tmp_path / "p.json")
    assert rc == 2 and err.count("\n") == 1, err
    assert __import__("re").search(match, err), err
    assert not (tmp_path / "p.json").exists()


def test_a_start_that_is_not_at_rest_is_allowed_and_said(capsys, tmp_path):
    rc, out, err = _run(capsys, "plan", CRANE_YAML, "--start", "0,0.1", "--out", tmp_path / "p.json")
    assert rc == 0, err
    assert "warning: the start (cart = 0 m, rope = 0.1 rad) is not a rest state" in out
    assert json.loads((tmp_path / "p.json").read_text())["warnings"]


def test_a_robustness_parameter_that_adds_nothing_is_reported(capsys, tmp_path):
    rc, out, err = _run(capsys, "plan", CRANE_YAML, "--robust", "L,m", "--out", tmp_path / "p.json")
    assert rc == 0, err
    data = json.loads((tmp_path / "p.json").read_text())
    assert data["robustness_not_imposed"] == ["m"]
    assert "warning: robustness to m was not added" in out
    unreachable = [c for c in data["dropped_conditions"] if c["kind"] == "unreachable"]
    assert [c["condition"] for c in unreachable] == ["d(x)/d(m)(tf) = 0"]  # the others are met
    assert all(abs(c["achieved"]) > 0.1 for c in unreachable)


def test_relative_model_path_is_relative_to_the_config_file(tmp_path, monkeypatch, capsys):
    folder = tmp_path / "project"
    folder.mkdir()
    shutil.copy(CRANE_PY, folder / "gantry_crane.py")
    shutil.copy(CRANE_YAML, folder / "crane.yaml")
    monkeypatch.chdir(tmp_path)  # not the config's folder
    rc, out, err = _run(capsys, "plan", "project/crane.yaml", "--duration", "3", "--out", "p.json")
    assert rc == 0, err
    assert json.loads(Path("p.json").read_text())["model_source"]["ref"] == str(folder / "gantry_crane.py")


def test_compare_uses_the_requested_range(capsys, tmp_path):
    rc, out, err = _run(capsys, "compare", CRANE_YAML, "--param", "L", "--range", "0.8:1.2:5", "--robust", "L",
                        "--duration", "4", "--out", tmp_path / "cmp")
    assert rc == 0, err
    data = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    (comp,) = data["comparisons"]
    assert comp["range"] == [0.8, 1.2]
    for cmd in comp["commands"]:
        assert cmd["worst_energy"] == pytest.approx(max(r["residual_energy"] for r in cmd["residual"]), rel=1e-12)
    robust = next(c for c in comp["commands"] if c["name"] == "robust L")
    nominal = next(c for c in comp["commands"] if c["name"] == "nominal")
    assert robust["worst_energy"] < nominal["worst_energy"] / 3
    findings = data["findings"]
    assert findings and all("30 %" not in f for f in findings)
    for name in ("nominal", "robust L", "ZV", "ZVD", "EI"):
        assert any(f.startswith(f"equal duration, torque mode: {name} (") and "over L in [0.8, 1.2]" in f
                   for f in findings), (name, findings)
    for f in findings:  # findings quote the tables
        if " beats " in f or " loses to " in f:
            assert f"{robust['worst_energy']:.3g} vs" in f


def test_worst_case_plan_and_spec_at_a_fixed_duration_with_a_user_model(capsys, tmp_path):
    rc, out, err = _run(capsys, "plan", CRANE_YAML, "--robust", "L=0.8:1.2", "--effort-limit", "2",
                        "--duration", "4", "--set", "m=0.6", "--out", tmp_path / "w.json")
    assert rc == 0, err
    data = json.loads((tmp_path / "w.json").read_text())
    assert data["robust_parameters"] == ["L=0.8:1.2"] and 0.8 <= data["worst_at"]["L"] <= 1.2
    rc, out, err = _run(capsys, "evaluate", tmp_path / "w.json", "--model", CRANE_PY, "--param", "L",
                        "--range", "0.8:1.2:9", "--out", tmp_path / "e.json")
    assert rc == 0, err
    worst = max(r["residual_energy"] for r in json.loads((tmp_path / "e.json").read_text())["results"])
    # PLAN.json carries the input sampled every 4 ms (the knots are 49 ms apart): a residual of 1e-8 J moves by
    # a few per cent between the exact input and the sampled one
    assert worst <= data["worst_energy"] * 1.05
    rc, out, err = _run(capsys, "plan", CRANE_YAML, "--spec-param", "L", "--spec-range", "0.8:1.2",
                        "--spec-max-energy", "1e-12", "--effort-limit", "2", "--duration", "4",
                        "--out", tmp_path / "s.json")
    assert rc == 1 and "the most robust plan at 4.000 s leaves a worst residual energy of" in err


def test_spec_mode_with_a_user_model(capsys, tmp_path):
    rc, out, err = _run(capsys, "plan", CRANE_YAML, "--spec-param", "L", "--spec-range", "0.9:1.1",
                        "--spec-max-energy", "1e-3", "--effort-limit", "2", "--duration", "auto",
                        "--spec-methods", "first", "--spec-grid", "5", "--out", tmp_path / "s.json")
    assert rc == 0, err
    data = json.loads((tmp_path / "s.json").read_text())
    assert data["model"] == "gantry_crane" and data["spec"]["success"]
    assert data["spec"]["chosen"]["worst_energy"] <= 1e-3 and data["peak_effort"] <= 2 + 1e-3
    rc, out, err = _run(capsys, "evaluate", tmp_path / "s.json", "--model", CRANE_PY, "--param", "L",
                        "--range", "0.9:1.1:5", "--out", tmp_path / "e.json")
    assert rc == 0, err
    assert max(r["residual_energy"] for r in json.loads((tmp_path / "e.json").read_text())["results"]) <= 1e-3 * 1.05


@pytest.mark.integration
def test_planner_node_plans_with_a_model_file_named_relative_to_its_params_file(tmp_path, monkeypatch):
    """planner_node --params-file crane.yaml started from another folder: the model file resolves against the
    params file, overrides and robustness work, and a parameter outside the model's domain is refused."""
    import os

    pytest.importorskip("rclpy")

    from conftest import listen_for_trajectories, wait_for
    from robust_planner.ros.client import PlannerClient
    from robust_planner.ros.launcher import start_node, stop_all

    monkeypatch.chdir(tmp_path)
    node = start_node("planner_node", ["--params-file", str(CRANE_YAML), "-p", "start_from:=parameter"],
                      int(os.environ["ROS_DOMAIN_ID"]),
                      tmp_path / "planner.log")
    client = PlannerClient()
    try:
        got = listen_for_trajectories(client, tmp_path / "planner.log")
        ok, reason = client.set_parameters({"model_parameters.L": -1.0})
        assert not ok and "model_parameters.L must be finite and > 0" in reason
        ok, reason = client.set_parameters({"goal_positions": [1.0, 1.0]})
        assert not ok and "is not a rest state" in reason and "rope" in reason
        ok, reason = client.set_parameters({"robust_parameters": "L", "duration": "4.0", "effort_limit": 1.0,
                                            "model_parameters.m": 0.6})
        assert ok, reason
        ok, message = client.plan(timeout=120.0)
        assert ok, message
        assert "gantry_crane: robust to L" in message
        assert wait_for(lambda: bool(got), 30.0)
        traj = got[-1]
        assert list(traj.joint_names) == ["cart"]
        assert traj.points[-1].positions[0] == pytest.approx(1.0, abs=1e-6)
        # the worst-case (minimax) method through the node: a box of the crane's rope length and load
        ok, reason = client.set_parameters({"robust_parameters": "L=0.8:1.2,m=0.4:0.8"})
        assert ok, reason
        n_before = len(got)
        ok, message = client.plan(timeout=180.0)
        assert ok and "robust to L=0.8:1.2,m=0.4:0.8" in message and "worst residual energy" in message, message
        assert wait_for(lambda: len(got) > n_before, 30.0)
        assert got[-1].points[-1].positions[0] == pytest.approx(1.0, abs=1e-5)
        efforts = [abs(e) for pt in got[-1].points for e in pt.effort]
        assert not efforts or max(efforts) <= 1.0 + 1e-3
    finally:
        client.close()
        codes = stop_all([node])
    assert codes == [0], (tmp_path / "planner.log").read_text()
