"""`robust-planner evaluate`: a plan file over a parameter range, in both execution modes."""
import json
from pathlib import Path
import pytest
from robust_planner.cli import main


ROOT = Path(__file__).resolve().parents[3]


FJ = str(ROOT / "config" / "flexible_joint.yaml")


MS = str(ROOT / "config" / "mass_spring.yaml")


@pytest.mark.parametrize("mode", ["torque", "position"])
@pytest.mark.slow
def test_evaluate(robust_plan, mode):
    out = robust_plan / f"eval_{mode}.json"
    assert main(["evaluate", str(robust_plan / "plan.json"), "--param", "k", "--range", "0.7:1.3:3",
                 "--mode", mode, "--out", str(out), "--plot", str(robust_plan / "eval.png")]) == 0
    data = json.loads(out.read_text())
    assert data["values"] == [0.7, 1.0, 1.3]
    res = data["results"]
    assert set(res[0]["peak_to_peak"]) == {"motor", "link"}
    assert res[1]["residual_energy"] < 1e-12 < res[0]["residual_energy"]
