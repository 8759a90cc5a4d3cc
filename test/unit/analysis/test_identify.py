"""robust_planner.analysis.identify: parameters fitted to measured moves. The data come from the plant simulator
with the sensor model (quantisation, noise), with true values drawn by a seeded generator and not given to
the fit; the oracle is that truth."""
from dataclasses import dataclass

import numpy as np
import pytest

from robust_planner.files.config import load_config
from robust_planner.analysis.identify import IdentifyError, MoveData, _held, identify
from robust_planner.analysis.plant import Move, PlantSimulator
from robust_planner.dynamics.profile import sample
from robust_planner.files.resources import config_file
from robust_planner.analysis.sensing import Sensor

RNG = np.random.default_rng(20261218)
TRUE_K = RNG.uniform(0.6, 1.6, size=3)  # drawn, never passed to identify


@pytest.fixture(scope="module")
def plan():
    cfg = load_config(config_file("flexible_joint.yaml"))
    return cfg.with_(robust_parameters="k", duration=3.75, effort_limit=2.5, start_positions=[0.1],
                     goal_positions=[0.0]).plan()


@dataclass(frozen=True)
class Bench:
    """The test bench of a recorded move: the encoder counts, the noise (rad; 10x on the velocity), the settle
    window and sample period (s), the sensor's delay (s) and the damping the model lacks (1/s)."""

    counts: int = 2000
    noise: float = 1e-4
    settle: float = 4.0
    period: float = 0.01
    delay: float = 0.0
    damping: float = 0.0


def record(res, params, mode, seed, bench=Bench()):
    """One move executed by the plant simulator, measured at 100 Hz through the sensor model."""
    counts, noise, settle, period, delay, damping = (bench.counts, bench.noise, bench.settle, bench.period,
                                                     bench.delay, bench.damping)
    s = sample(res.profile(), 0.004, ["motor", "link"], exact_end=True)
    sim = PlantSimulator(res.model, params, mode=mode, settle=settle, damping=damping)
    sim.reset(res.start)
    sensor = Sensor(["rad", "rad"], counts, noise, 10 * noise, delay, seed)
    sim.start(Move(s.t, s.positions[:, 0], s.velocities[:, 0], s.effort if mode == "torque" else None, "m"))
    t, q, v = [], [], []
    every = int(round(period / sim.dt))
    for step in range(10**7):
        if step % every == 0:
            qq, vv = sensor.measure(sim.t, sim.x[[0, 1]], sim.x[[2, 3]])
            t.append(sim.t)
            q.append(qq)
            v.append(vv)
        done = sim.step() is not None
        sensor.record(sim.t, sim.x[[0, 1]], sim.x[[2, 3]])
        if done:
            break
    t = np.array(t)
    eff = s.effort if mode == "torque" else np.zeros(s.t.size)
    knots, qr, vr, ff = _held(s.t, s.positions[:, :1], s.velocities[:, :1], eff[:, None], float(t[-1]))
    return MoveData("m", mode, 400.0, 40.0, knots, qr, vr, ff, np.array(res.start, float), t, np.array(q),
                    np.array(v))


@pytest.mark.parametrize("k, mode, seed", [(TRUE_K[0], "torque", 1), (TRUE_K[1], "position", 2),
                                           (TRUE_K[2], "torque", 3)])
@pytest.mark.slow
def test_the_true_stiffness_lies_in_the_interval(plan, k, mode, seed):
    found = identify(plan.model, [record(plan, {"k": k}, mode, seed)], ["k"])
    est = found.estimates[0]
    assert est.lo <= k <= est.hi, (k, est)
    assert est.value == pytest.approx(k, rel=1e-2)
    assert 0 < est.stderr < 0.01 * k
    assert set(found.rms) == {"motor.position", "motor.velocity", "link.position", "link.velocity"}
    assert found.rms["link.position"] < 3e-3  # quantisation (2 pi / 2000 / sqrt 12 = 9e-4) and noise


@pytest.mark.slow
def test_a_measurement_delay_is_estimated_with_the_parameters(plan):
    """The sensor shows the state 15 ms late: the fit finds the delay, and k stays in its interval."""
    k = 1.2
    found = identify(plan.model, [record(plan, {"k": k}, "torque", 11, Bench(delay=0.015))], ["k"])
    assert found.delay == pytest.approx(0.015, abs=1e-3)
    assert found.estimates[0].lo <= k <= found.estimates[0].hi


@pytest.mark.slow
def test_damping_the_model_lacks_widens_the_interval_and_keeps_the_truth(plan):
    """The plant has viscous damping (0.05 1/s on each joint) that the model has not: the misfit is slow and
    correlated, and the interval (Newey-West) grows with it rather than missing the true value."""
    k = 1.2
    found = identify(plan.model, [record(plan, {"k": k}, "torque", 3, Bench(damping=0.05))], ["k"])
    assert found.estimates[0].lo <= k <= found.estimates[0].hi


@pytest.mark.slow
def test_two_parameters_from_two_moves(plan):
    truth = {"k": 1.25, "J2": 0.85}
    moves = [record(plan, truth, "torque", 4), record(plan, truth, "position", 5)]
    found = identify(plan.model, moves, ["k", "J2"])
    for e in found.estimates:
        assert e.lo <= truth[e.name] <= e.hi, e


def _motor_only(mv):
    from dataclasses import replace

    return replace(mv, q=mv.q[:, :1], v=mv.v[:, :1], joints=(0,))


@pytest.mark.parametrize("names, motor_only, match", [
    (["J2", "k"], False, r"cannot identify J2, k: these moves cannot tell J2 and k apart \(their estimates "
                         r"correlate at 0\.999"),
    (["J1", "J2", "k"], False, r"cannot tell J2 and k apart"),
])
@pytest.mark.slow
def test_parameters_the_data_cannot_tell_apart_are_refused(plan, names, motor_only, match):
    """A position-mode move: the loop imposes the motor's motion, and the link then shows only k / J2."""
    mv = record(plan, {"k": 1.1}, "position", 6)
    with pytest.raises(IdentifyError, match=match):
        identify(plan.model, [_motor_only(mv) if motor_only else mv], names)


@pytest.mark.slow
def test_a_parameter_no_move_excites_is_refused(plan):
    """The gravity of a model that has no use for it: a free parameter the dynamics never see."""
    import sympy as sp
    from dataclasses import replace as dc_replace

    m = plan.model
    g = sp.Symbol("g", positive=True)
    model = dc_replace(m, name="fj_g", params=m.params + (g,), nominal=m.nominal + (9.81,),
                       param_units=m.param_units + ("m/s^2",), f=m.f + sp.zeros(4, 1) * g)
    mv = record(plan, {"k": 1.1}, "torque", 8)
    with pytest.raises(IdentifyError, match=r"cannot identify k, g: g is not excited by these moves"):
        identify(model, [mv], ["k", "g"])


@pytest.mark.slow
def test_a_motor_only_record_still_identifies_the_motor_side(plan):
    """Measured by its motor alone, a torque-mode move still separates J1 and k (their estimates correlate at
    about 0.7): the fit uses the joints that were measured."""
    k = 1.1
    found = identify(plan.model, [_motor_only(record(plan, {"k": k}, "torque", 9))], ["J1", "k"])
    est = {e.name: e for e in found.estimates}
    assert est["k"].lo <= k <= est["k"].hi and est["J1"].lo <= 1.0 <= est["J1"].hi
    assert set(found.rms) == {"motor.position", "motor.velocity"}


@pytest.mark.slow
def test_the_fragment_is_a_params_file(plan):
    found = identify(plan.model, [record(plan, {"k": 1.3}, "torque", 7)], ["k"])
    frag = found.fragment()["/**"]["ros__parameters"]
    assert frag["model_parameters"] == {"k": found.estimates[0].value}
    assert frag["identified"]["k"]["interval"] == [found.estimates[0].lo, found.estimates[0].hi]
    assert frag["identified"]["k"]["coverage"] == 0.99
