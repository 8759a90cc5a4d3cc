"""MoveMonitor against the plant simulator's own report (analysis/plant.py): the same move, its states fed at
100 Hz as a plant publishes them; tracking error against the plan's own samples."""
import numpy as np
import pytest

from robust_planner.analysis.monitor import MoveMonitor
from robust_planner.analysis.plant import Move, PlantSimulator
from robust_planner.dynamics.profile import sample
from robust_planner.files.config import load_config
from robust_planner.files.resources import config_file


@pytest.fixture(scope="module")
def plan():
    cfg = load_config(config_file("flexible_joint.yaml"))
    res = cfg.with_(robust_parameters="k", duration=3.75, effort_limit=2.5).plan()  # the paper's plan
    assert res.success, res.message
    return res


def _executed(res, k, mode, settle=1.0):
    """The plant's report and its states every 10 ms from the move's start (stamps on the plant clock)."""
    prof = res.profile()
    s = sample(prof, 0.004, ["motor", "link"], exact_end=True)
    sim = PlantSimulator(prof.model, {"k": k}, mode=mode, settle=settle)
    sim.reset(prof.start)
    sim.start(Move(s.t, s.positions[:, 0], s.velocities[:, 0], s.effort, label="m"))
    m = prof.model
    pos = [m.state_index(j.position) for j in m.joints]
    vel = [m.state_index(j.velocity) for j in m.joints]
    states, report, step = [(sim.t, sim.x[pos].copy(), sim.x[vel].copy())], None, 0
    while report is None:
        report = sim.step()
        step += 1
        if step % 10 == 0 or report is not None:  # and the plant's last state of the window
            states.append((sim.t, sim.x[pos].copy(), sim.x[vel].copy()))
    return s, report, states


@pytest.mark.parametrize("k, mode", [(1.0, "torque"), (1.3, "torque"), (0.7, "position")])
def test_residual_matches_the_plant_report(plan, k, mode):
    """Energy at tf to 1e-4 relative (the plant keeps the state at its last sample, 1 us after tf; the monitor
    the measurement at tf); peak-to-peak over the window
    sampled at 100 Hz instead of 1 kHz: within 3 % (or 1e-5 rad)."""
    s, report, states = _executed(plan, k, mode)
    model = plan.model
    mon = MoveMonitor(model, plan.parameters | {"k": k}, ["motor", "link"], s.t, s.positions, float(s.t[-1]), 1.0)
    for t, q, v in states:
        mon.feed(t, ["link", "motor"], [q[1], q[0]], [v[1], v[0]])  # any order on the wire
    assert mon.done
    r = mon.residual()
    assert r.energy == pytest.approx(report.residual_energy, rel=1e-4, abs=1e-10)  # abs: a plan at rest
    assert r.peak_to_peak == pytest.approx([report.peak_to_peak["motor"], report.peak_to_peak["link"]],
                                           rel=0.03, abs=1e-5)
    assert r.samples == pytest.approx(101, abs=2)


def test_tracking_error_is_zero_on_the_plan_and_the_offset_otherwise(plan):
    s = sample(plan.profile(), 0.004, ["motor", "link"], exact_end=True)
    mon = MoveMonitor(plan.model, plan.parameters, ["motor", "link"], s.t, s.positions, float(s.t[-1]), 0.5)
    for k in range(0, s.t.size, 25):
        tm, err = mon.feed(100.0 + s.t[k], ["motor", "link"], s.positions[k] + [0.0, 0.01], s.velocities[k])
        assert tm == pytest.approx(s.t[k], abs=1e-9)
        assert err == pytest.approx([0.0, 0.01], abs=1e-9)


@pytest.mark.parametrize("names, position, velocity, stamp", [
    (["motor"], [0.0], [0.0], 1.0),  # a joint missing
    (["motor", "link"], [0.0], [0.0, 0.0], 1.0),  # lengths differ
    (["motor", "link"], [np.nan, 0.0], [0.0, 0.0], 1.0),  # not finite
    (["motor", "link"], [0.0, 0.0], [0.0, 0.0], 0.5),  # older than the last one
])
def test_unusable_measurements_are_skipped(plan, names, position, velocity, stamp):
    s = sample(plan.profile(), 0.004, ["motor", "link"], exact_end=True)
    mon = MoveMonitor(plan.model, plan.parameters, ["motor", "link"], s.t, s.positions, float(s.t[-1]), 0.5)
    mon.feed(0.9, ["motor", "link"], [0.0, 0.0], [0.0, 0.0])
    assert mon.feed(stamp, names, position, velocity) is None
    assert mon.elapsed == 0.0


def test_residual_before_tf_and_bad_shapes_raise(plan):
    s = sample(plan.profile(), 0.004, ["motor", "link"], exact_end=True)
    mon = MoveMonitor(plan.model, plan.parameters, ["motor", "link"], s.t, s.positions, float(s.t[-1]), 0.5)
    with pytest.raises(ValueError, match="no measurement at or after tf"):
        mon.residual()
    with pytest.raises(ValueError, match=r"expected positions of shape \(K, 2\)"):
        MoveMonitor(plan.model, plan.parameters, ["motor"], s.t, s.positions[:, :1], 1.0, 0.5)
