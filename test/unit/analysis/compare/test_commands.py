"""Comparison with input shapers: shapers, base commands, equal-peak stretching, findings, CLI."""

import math
import numpy as np
import pytest
from conftest import FJ_GOAL, FJ_START
from robust_planner.analysis import compare as C
from robust_planner.analysis.compare import commands as CC
from robust_planner.errors import PlannerError
from robust_planner.methods.evaluation import residual

START, GOAL = np.array(FJ_START), np.array(FJ_GOAL)

P = {"J1": 1.0, "J2": 1.0, "k": 1.0}

@pytest.mark.parametrize("kwargs, match", [
    (dict(param="c"), "has no parameter 'c'"),
    (dict(values=np.array([0.0, 1.0])), "value of k must be finite and > 0"),
    (dict(values=np.array([1.0])), ">= 2 finite numbers"),
    (dict(modes=("velocity",)), "mode must be one of torque, position"),
    (dict(duration=None, effort_limit=None), "needs a duration .* or an effort limit"),
    (dict(robust=()), "at least one robust parameter"),
    (dict(robust=("q",)), "has no parameter 'q'"),
])
def test_run_comparison_rejects_bad_input(fj, kwargs, match):
    args = dict(param="k", values=np.array([0.7, 1.3]), modes=("torque",), robust=("k",), duration=5.0,
                effort_limit=None)
    args.update(kwargs)
    with pytest.raises(PlannerError, match=match):
        C.run_comparison(C.CompareRequest(fj, FJ_START, FJ_GOAL, P, **args))


@pytest.mark.slow
def test_equal_duration_comparison_flexible_joint(fj):
    """All commands last 5 s; the robust plan beats the nominal plan over +-30 %; ZVD/EI fit in torque mode."""
    comps = C.run_comparison(C.CompareRequest(fj, FJ_START, FJ_GOAL, P, "k", np.array([0.7, 1.0, 1.3]), ("torque",),
                                              ("k",), 5.0, None, settle=6.0))
    (c,) = comps
    names = [m.name for m in c.metrics]
    assert names == ["nominal", "robust k (torque plan)", "robust k (position plan)", *C.SHAPERS]
    # 1.5 and 2 periods of the 1.414 rad/s mode (6.7 s, 8.9 s) are longer than the move: reported, not built
    assert {m.name for m in c.metrics if m.note.startswith("does not fit")} == {"2-hump EI", "3-hump EI"}
    for m in c.metrics:
        if m.note.startswith("does not fit"):
            assert math.isnan(m.duration)
            continue
        assert m.duration == pytest.approx(5.0, abs=1e-9)
        # plans are vibration free on the nominal plant; ZV / ZVD / MZV / 2-hump EI leave the cubic spring
        # term's share; EI and 3-hump EI leave their tolerable 5 % by design
        bound = {"EI": 1e-4, "3-hump EI": 1e-4, "SI": 1e-4, "ZV": 1e-7, "ZVD": 1e-7, "MZV": 1e-7,
                 "2-hump EI": 1e-7}.get(m.name, 1e-11)
        assert m.residual_energy[1] < bound, m.name
    assert c.metric("robust k (torque plan)").worst_energy < 0.2 * c.metric("nominal").worst_energy






@pytest.mark.slow
def test_several_robust_methods_compared(fj):
    """compare takes several robust methods (first order, second order, plant copies) side by side."""
    comps = C.run_comparison(C.CompareRequest(fj, FJ_START, FJ_GOAL, P, "k", np.array([0.7, 1.0, 1.3]), ("torque",),
                                              [("k",), ("k^2",), ("k@0.7", "k@1.3")], 6.0, None, settle=4.0))
    names = [m.name for m in comps[0].metrics]
    for label in ("k", "k^2", "k@0.7,k@1.3"):
        assert f"robust {label} (torque plan)" in names
    e = {m.name: m.residual_energy for m in comps[0].metrics}
    # the copies bring the k = 0.7 and k = 1.3 plants to rest exactly
    assert e["robust k@0.7,k@1.3 (torque plan)"][0] < 1e-10 and e["robust k@0.7,k@1.3 (torque plan)"][2] < 1e-10
    assert max(e["robust k^2 (torque plan)"]) < max(e["robust k (torque plan)"])


_ROOT = __import__("pathlib").Path(__file__).resolve().parents[4]


def _belt(c: float):
    from robust_planner.files.config import load_config
    cfg = load_config(_ROOT / "test" / "models" / "belt_drive.yaml")
    return cfg.model, {**cfg.model.parameter_values(), "c": c}


@pytest.mark.slow
@pytest.mark.parametrize("c", [0.2, 0.0])
def test_shapers_of_a_damped_belt_drive_cancel_its_mode(c):
    """The belt drive is linear: a zero-vibration shaper designed for the damped mode leaves no residual energy
    (independent simulation of the shaped command), and none of the rigid body's rounding is taken for a mode."""
    m, p = _belt(c)
    start, goal = np.zeros(4), np.array([0.2, 0.2, 0.0, 0.0])
    designs = CC.shaper_designs(m, goal, p, "torque", ("k", 32.0, 48.0))
    assert list(designs) == list(C.SHAPERS)
    base = C.rigid_profile(m, start, goal, p, 0.8)
    unshaped = residual(base, None, "torque").residual_energy
    for kind, (A, ts, note) in designs.items():
        assert ts[-1] < 2.01 * 2 * math.pi / 10.3246, (kind, ts[-1])  # at most 2 periods: no shaper of 1.2e8 s
        assert ("9.2376-11.3137 rad/s" if kind == "SI" else "at 10.3280 rad/s") in note
        e = residual(C.shaped_profile(base, A, ts), None, "torque").residual_energy
        bound = {"ZV": 1e-12, "ZVD": 1e-12, "MZV": 1e-12, "2-hump EI": 1e-12}.get(kind, 0.05**2 * (1 + 1e-3))
        assert e <= bound * unshaped, (kind, e / unshaped)
    if c > 0:
        A, ts = C.shaper("ZVD", C.natural_frequency(m, goal, p, "torque"))  # the undamped design leaves some
        assert residual(C.shaped_profile(base, A, ts), None, "torque").residual_energy > 1e-7 * unshaped


@pytest.mark.slow
def test_the_double_pendulum_crane_gets_one_shaper_per_mode():
    from robust_planner.files.config import load_config
    cfg = load_config(_ROOT / "examples" / "double_pendulum_crane.yaml")
    m, p = cfg.model, cfg.model.parameter_values()
    start, goal = np.zeros(6), np.array([1.0, 0, 0, 0, 0, 0])
    designs = CC.shaper_designs(m, goal, p, "torque", None)
    A, ts, note = designs["ZVD"]
    assert note.startswith("designed at 2 modes: ") and A.size == 9
    base = C.rigid_profile(m, start, goal, p, 2.0)
    both = residual(C.shaped_profile(base, A, ts), None, "torque").residual_energy
    first = residual(C.shaped_profile(base, *C.shaper("ZVD", C.natural_frequency(m, goal, p, "torque"))), None,
                     "torque").residual_energy
    assert both < 1e-3 * first  # the second mode, left alone, dominates the single-mode shaper's residual


def test_a_range_that_damps_the_mode_out_keeps_the_nominal_design():
    """c from 40 to 60 N s/m makes the belt overdamped (zeta > 5): SI falls back to the nominal mode."""
    m, p = _belt(0.2)
    designs = CC.shaper_designs(m, np.array([0.2, 0.2, 0.0, 0.0]), p, "torque", ("c", 40.0, 60.0))
    A, ts, note = designs["SI"]
    assert "10.3280-10.3280 rad/s, zeta 0.0258-0.0258" in note and A.sum() == pytest.approx(1.0)


# --- joint limits: a command that breaks one is reported, the check judged by an ODE of this test's own --------
def _motor_velocity_peak(prof, J1=1.0, J2=1.0, k=1.0):
    """max |w1| of the flexible joint under prof's torque, integrated here (scipy, the model's equations written
    out: J1 w1' = k (dq + dq^3) + u, J2 w2' = -k (dq + dq^3), dq = q2 - q1), over the move and 1 s after it
    (u = 0 after tf: the spring holds no torque at rest)."""
    from scipy.integrate import solve_ivp

    tf = prof.duration

    def rhs(t, x):
        q1, q2, w1, w2 = x
        s = k * ((q2 - q1) + (q2 - q1) ** 3)
        u = prof.u_many(np.array([t]))[0, 0] if t <= tf else 0.0  # at rest after tf: no holding torque
        return [w1, w2, (s + u) / J1, -s / J2]

    t = np.linspace(0.0, tf + 1.0, 4001)
    sol = solve_ivp(rhs, (0.0, tf + 1.0), prof.start, t_eval=t, rtol=1e-10,
                    atol=1e-12, max_step=1e-3)
    return float(np.max(np.abs(sol.y[2])))


@pytest.mark.parametrize("factor, broken", [(0.97, True), (1.03, False)])
def test_a_shaped_command_that_breaks_a_velocity_limit_is_reported(fj, factor, broken):
    from robust_planner.methods.limits import parse_joint_limits

    A, ts = C.shaper("ZV", math.sqrt(2.0))
    prof = C.shaped_profile(C.rigid_profile(fj, START, GOAL, P, 1.5), A, ts)
    peak = _motor_velocity_peak(prof)
    limits = parse_joint_limits(fj, ["motor", "link"], {"motor": {"has_velocity_limits": True,
                                                                  "max_velocity": factor * peak}})
    found = CC.broken_limits(prof, "torque", limits)
    assert bool(found) is broken, (peak, found)
    if broken:
        assert found[0].label == "motor velocity" and abs(found[0].peak) == pytest.approx(peak, rel=2e-3)
        assert CC.limits_note(found).startswith("breaks a joint limit: |motor velocity| <= ")


def test_no_limits_nothing_broken(fj):
    from robust_planner.methods.limits import NO_LIMITS

    prof = C.rigid_profile(fj, START, GOAL, P, 3.0)
    assert CC.broken_limits(prof, "torque", NO_LIMITS) == []


@pytest.mark.slow
def test_compare_with_limits_plans_within_them_and_flags_the_shapers(fj):
    """|w1| <= 0.08 at 3.75 s: the nominal plan meets it (checked by this test's ODE); ZV's command breaks it and
    is a row without numbers that says so."""
    from robust_planner.methods.limits import parse_joint_limits

    limits = parse_joint_limits(fj, ["motor", "link"], {"motor": {"has_velocity_limits": True, "max_velocity": 0.08}})
    (c,) = C.run_comparison(C.CompareRequest(fj, FJ_START, FJ_GOAL, P, "k", np.array([0.8, 1.2]), ("torque",),
                                              ("k",), 3.75, None, settle=2.0, limits=limits))
    cmd = {m.name: m for m in c.commands}
    assert cmd["nominal"].profile is not None
    assert _motor_velocity_peak(cmd["nominal"].profile) <= 0.08 * (1 + 1e-3)
    assert cmd["ZV"].profile is None and "breaks a joint limit: |motor velocity| <= 0.08" in cmd["ZV"].note
    assert "breaks a joint limit" in c.metric("ZV").note and math.isnan(c.metric("ZV").worst_energy)
