"""The plant node's fixed-step simulator, directly (no DDS): oracle is the offline evaluation (solve_ivp)."""
import pytest

from robust_planner.config import load_config
from robust_planner.errors import PlanInputError
from robust_planner.evaluation import residual
from robust_planner.plant import Move, PlantSimulator
from robust_planner.profile import sample
from robust_planner.resources import config_file


@pytest.fixture(scope="module")
def plans():
    cfg = load_config(config_file("flexible_joint.yaml"))
    return {name: cfg.with_(robust_parameters=robust, duration=3.75, effort_limit=2.5).plan()
            for name, robust in (("nominal", []), ("robust", ["k"]))}


def _run(res, k, mode="torque", settle=5.0):
    prof = res.profile()
    s = sample(prof, 0.001, exact_end=True)
    act = 0  # the motor
    sim = PlantSimulator(prof.model, {"k": k}, mode=mode, settle=settle)
    sim.reset(prof.start)
    sim.start(Move(s.t, s.positions[:, act], s.velocities[:, act], s.effort, label="m"))
    for _ in range(int((s.t[-1] + settle) / sim.dt) + 10):
        rep = sim.step()
        if rep is not None:
            return rep, prof
    raise AssertionError("no report after the settle window")


@pytest.mark.parametrize("name, k", [("nominal", 1.0), ("nominal", 1.3), ("robust", 1.3), ("robust", 0.7)])
def test_residual_energy_matches_the_offline_evaluation(plans, name, k):
    """RK4 at 1 kHz on the sampled effort against solve_ivp on the continuous plan (rtol 5 %, atol 1e-6)."""
    rep, prof = _run(plans[name], k)
    oracle = residual(prof, {"k": k}, "torque", settle=5.0)
    assert rep.residual_energy == pytest.approx(oracle.residual_energy, rel=0.05, abs=1e-6)
    assert rep.peak_effort <= 2.5 + 1e-3 and rep.duration == pytest.approx(prof.duration, abs=2e-6)
    assert set(rep.peak_to_peak) == {"motor", "link"}


def test_robust_plan_leaves_less_than_the_nominal_on_a_k_1_3_plant(plans):
    assert _run(plans["robust"], 1.3)[0].residual_energy < 0.2 * _run(plans["nominal"], 1.3)[0].residual_energy


@pytest.mark.parametrize("kw, match", [
    ({"mode": "bogus"}, "mode must be torque or position"),
])
def test_bad_settings(kw, match):
    cfg = load_config(config_file("flexible_joint.yaml"))
    with pytest.raises(PlanInputError, match=match):
        PlantSimulator(cfg.model, {}, **kw)
