"""The plant node's fixed-step simulator, directly (no DDS): oracle is the offline evaluation (solve_ivp)."""
import pytest

from robust_planner.files.config import load_config
from robust_planner.errors import PlanInputError
from robust_planner.methods.evaluation import residual
from robust_planner.analysis.plant import Move, PlantSimulator
from robust_planner.dynamics.profile import sample
from robust_planner.files.resources import config_file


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


@pytest.mark.slow
def test_robust_plan_leaves_less_than_the_nominal_on_a_k_1_3_plant(plans):
    assert _run(plans["robust"], 1.3)[0].residual_energy < 0.2 * _run(plans["nominal"], 1.3)[0].residual_energy


@pytest.mark.parametrize("kw, match", [
    ({"mode": "bogus"}, "mode must be torque or position"),
])
def test_bad_settings(kw, match):
    cfg = load_config(config_file("flexible_joint.yaml"))
    with pytest.raises(PlanInputError, match=match):
        PlantSimulator(cfg.model, {}, **kw)


def _reference_energy(prof, s, k):
    """Oracle: DOP853 (rtol 1e-11) on the model's own f under the same linearly interpolated 4 ms effort,
    integrated knot to knot, the residual energy at tf."""
    import numpy as np
    import sympy as sp
    from scipy.integrate import solve_ivp

    m = prof.model
    p = [{"J1": 1.0, "J2": 1.0, "k": k}[nm] for nm in m.param_names]
    f = sp.lambdify((m.states, m.inputs, m.params), list(m.f))
    energy = sp.lambdify((m.states, m.inputs, m.params), m.energy)
    x = np.asarray(prof.start, dtype=float)
    for a, b, ua, ub in zip(s.t[:-1], s.t[1:], s.effort[:-1], s.effort[1:]):
        x = solve_ivp(lambda t, z: f(z, [ua + (ub - ua) * (t - a) / (b - a)], p), (a, b), x, method="DOP853",
                      rtol=1e-11, atol=1e-13).y[:, -1]
    return float(energy(x, [s.effort[-1] * 0], p) - energy(np.zeros(m.n), [0.0], p))


@pytest.mark.parametrize("period, k", [(0.004, 1.3), (0.004, 0.7), (0.0035, 1.3)])
def test_the_plants_report_agrees_with_an_offline_reference_to_half_a_percent(plans, period, k):
    """The published 4 ms samples (and an odd period whose knots fall between the 1 kHz steps): the plant's
    steps are split at the knots and at the end of the move, where the torque drops to zero."""
    prof = plans["robust"].profile()
    s = sample(prof, period, exact_end=True)
    sim = PlantSimulator(prof.model, {"k": k}, mode="torque", settle=0.5)
    sim.reset(prof.start)
    sim.start(Move(s.t, s.positions[:, 0], s.velocities[:, 0], s.effort, label="m"))
    rep = None
    while rep is None:
        rep = sim.step()
    assert rep.residual_energy == pytest.approx(_reference_energy(prof, s, k), rel=5e-3)


def _two_carts():
    """Two masses (1 kg, 2 kg), each driven by its own force, and a third state-free check: the simplest plant
    with two actuated joints."""
    import sympy as sp

    from robust_planner.models.base import Joint, Model

    x, y, vx, vy, fx, fy = sp.symbols("x y vx vy fx fy", real=True)
    return Model(name="two_carts", states=(x, y, vx, vy), state_units=("m", "m", "m/s", "m/s"), inputs=(fx, fy),
                 input_units=("N", "N"), params=(), nominal=(), param_units=(), f=sp.Matrix([vx, vy, fx, fy / 2]),
                 joints=(Joint("a", "x", "vx", True), Joint("b", "y", "vy", True)), effort_input=("fx", "fy"),
                 energy=(vx**2 + 2 * vy**2) / 2)


@pytest.mark.parametrize("mode", ["torque", "position"])
def test_every_actuated_joint_is_driven_by_its_own_input(mode):
    import numpy as np

    from robust_planner.methods.planning import plan, PlanRequest

    model = _two_carts()
    res = plan(PlanRequest(model, [0, 0, 0, 0], [0.3, -0.2, 0, 0], 1.0))
    assert res.success, res.message
    s = sample(res.profile(), 0.001, exact_end=True)
    np.testing.assert_allclose(s.joint_efforts[10], res.inputs(np.array([s.t[10]]))[0], rtol=1e-12)
    sim = PlantSimulator(model, {}, mode=mode, settle=0.5)
    sim.reset([0, 0, 0, 0])
    # the position loop gets the efforts as feedforward: each cart tracks its own reference
    sim.start(Move(s.t, s.positions[:, :2], s.velocities[:, :2], s.joint_efforts[:, :2], label="m"))
    rep = None
    while rep is None:
        rep = sim.step()
    np.testing.assert_allclose(sim.x[:2], [0.3, -0.2], atol=2e-6)
    assert rep.residual_energy < 1e-9
    assert rep.peak_effort == pytest.approx(np.max(np.abs(s.joint_efforts[:-1])), rel=0.05)


def test_a_move_with_the_wrong_number_of_joints_is_refused():
    import numpy as np

    sim = PlantSimulator(_two_carts(), {}, mode="torque")
    t = np.linspace(0, 1, 5)
    with pytest.raises(PlanInputError, match=r"position must have one column per actuated joint \(2\)"):
        sim.check(Move(t, t, t, t))


@pytest.mark.parametrize("mode", ["torque", "position"])
def test_an_arm_under_gravity_is_held_at_rest_and_after_a_move(mode):
    """The vertical two-link arm (a user's model file): put at its deflected rest the plant holds it there (the
    drive's holding effort), and a planned move's last effort, the holding effort at the goal, keeps it there
    after the settle window; judged by the state alone (no drift over seconds)."""
    from pathlib import Path

    import numpy as np

    cfg = load_config(Path(__file__).resolve().parents[2] / "models" / "two_link_vertical.yaml")
    start = np.array(cfg.start_state)
    sim = PlantSimulator(cfg.model, cfg.parameters, mode, dt=1e-3, settle=0.5, x=start)
    for _ in range(1000):
        sim.step()
    np.testing.assert_allclose(sim.x, start, atol=1e-9)
    plan = cfg.plan(warm_start=False)
    assert plan.success, plan.message
    s = sample(plan.profile(), 0.004, cfg.joint_names, exact_end=True)
    act = [0, 1]  # motor1, motor2
    sim.start(Move(s.t, s.positions[:, act], s.velocities[:, act], s.joint_efforts[:, act], "up"))
    report = None
    while report is None:
        report = sim.step()
    for _ in range(2000):  # two seconds after the report: no move, the last effort held
        sim.step()
    goal = np.array(cfg.goal_state)
    np.testing.assert_allclose(sim.x, goal, atol=2e-4)
    assert abs(goal[2] - 0.5) > 1e-2  # at the deflected goal, not at straight links
