"""Spec mode: the shortest plan whose worst case over a parameter range meets a residual-energy spec."""
import json

import numpy as np
import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.cli import main
from robust_planner.errors import PlanInputError, PlannerError
from robust_planner.methods.evaluation import residual
from robust_planner.methods.planning import plan, PlanOptions, PlanRequest
from robust_planner.methods.spec import Spec, SpecTask, methods, search, worst_case


@pytest.mark.parametrize("kw, match", [
    (dict(param="c"), "has no parameter 'c'"),
    (dict(lo=1.3, hi=0.7), "LO <= HI"),
    (dict(lo=0.0), r"value of k must be finite and > 0 \(declared so in model"),
    (dict(max_energy=0.0), "max energy must be > 0"),
    (dict(effort_limit=float("inf")), "effort limit > 0"),
    (dict(mode="speed"), "spec mode must be one of torque, position"),
    (dict(grid=2), ">= 3 values"),
])
def test_spec_rejects_bad_input(fj, kw, match):
    args = dict(param="k", lo=0.7, hi=1.3, max_energy=1e-5, effort_limit=2.5)
    args.update(kw)
    with pytest.raises(PlannerError, match=match):
        Spec(**args).check(fj)


def test_methods_cover_multi_model_second_first_nominal():
    names = [m[0] for m in methods(Spec("k", 0.7, 1.3, 1e-5, 2.5))]
    terms = [m[1] for m in methods(Spec("k", 0.7, 1.3, 1e-5, 2.5))]
    assert names[0] == "worst case" and names[3:] == ["second order", "first order", "nominal"]
    assert terms[0] == ("k=0.7:1.3",)
    assert terms[1] == ("k@0.7", "k@1.3") and terms[2] == ("k@0.76", "k@1.24") and terms[3] == ("k^2",)


@pytest.mark.slow
def test_search_finds_the_shortest_method_meeting_a_loose_spec(fj):
    """Narrow range, loose spec, two methods: the chosen plan is the shortest that meets the spec."""
    spec = Spec("k", 0.9, 1.1, 2e-4, 2.5, grid=5, resolution=0.02)
    res = search(SpecTask(fj, FJ_START, FJ_GOAL, fj.parameter_values(), spec), only=["first", "nominal"])
    assert res.success and res.status == 0, res.message
    assert res.method.name in ("first order", "nominal") and res.method.worst_energy <= 2e-4
    for other in res.runners_up:
        assert not other.met or other.duration >= res.method.duration - 1e-9, other
    # independent check of the worst case on a finer grid of the nonlinear plant
    prof = res.plan.profile()
    worst = max(residual(prof, {"k": k}, "torque").residual_energy for k in np.linspace(0.9, 1.1, 9))
    assert worst <= 2.2e-4
    assert res.plan.peak_effort <= 2.5 + 1e-3 and res.plan.duration == pytest.approx(res.method.duration)
    # one step shorter, the chosen method misses the spec or the limit
    shorter = plan(PlanRequest(fj, FJ_START, FJ_GOAL, res.method.duration - 0.05, res.method.terms, 2.5, options=PlanOptions(tol=1e-4)))
    assert not shorter.success or worst_case(shorter, spec)[0] > 2e-4 * 0.999


@pytest.mark.slow
def test_search_fails_clearly_when_no_method_reaches_the_spec(fj):
    spec = Spec("k", 0.7, 1.3, 1e-12, 2.5, grid=3, t_max=2.5)
    res = search(SpecTask(fj, FJ_START, FJ_GOAL, fj.parameter_values(), spec), only=["nominal"], workers=1)
    assert not res.success and res.status == 1 and res.plan is None
    assert "no method keeps the residual energy <= 1e-12 for k in [0.7, 1.3] within 2.5 s" in res.message


def test_search_rejects_unknown_methods(fj):
    with pytest.raises(PlanInputError, match="no method named"):
        search(SpecTask(fj, FJ_START, FJ_GOAL, fj.parameter_values(), Spec("k", 0.7, 1.3, 1e-5, 2.5)), only=["magic"])


@pytest.mark.parametrize("extra, match", [
    (["--spec-param", "k"], "needs --spec-param, --spec-range LO:HI and --spec-max-energy together"),
    (["--spec-param", "k", "--spec-range", "0.7:1.3", "--spec-max-energy", "1e-5", "--robust", "k"],
     "exclude each other"),
    (["--spec-param", "k", "--spec-range", "0.7:1.3", "--spec-max-energy", "1e-5", "--effort-limit", "2.5"],
     "give --duration auto (the shortest move meeting the spec) or --duration T"),
    (["--spec-param", "k", "--spec-range", "0.7", "--spec-max-energy", "1e-5", "--duration", "auto",
      "--effort-limit", "2.5"], "--spec-range must be LO:HI"),
    (["--spec-param", "k", "--spec-range", "0.7:1.3", "--spec-max-energy", "1e-5", "--duration", "auto"],
     "needs an effort limit"),
])
def test_spec_cli_errors_are_one_line(tmp_path, capsys, extra, match):
    out = tmp_path / "p.json"
    rc = main(["plan", "config/flexible_joint.yaml", "--out", str(out)] + extra)
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and match in err, err
    assert not out.exists()


@pytest.mark.slow
def test_spec_cli_writes_the_chosen_plan(tmp_path, capsys):
    out = tmp_path / "p.json"
    rc = main(["plan", "config/flexible_joint.yaml", "--spec-param", "k", "--spec-range", "0.9:1.1",
               "--spec-max-energy", "2e-4", "--spec-grid", "5", "--spec-methods", "first,nominal",
               "--effort-limit", "2.5", "--duration", "auto", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    data = json.loads(out.read_text())
    assert data["success"]
    chosen = data["spec"]["chosen"]
    assert chosen["met"] and chosen["worst_energy"] <= 2e-4 and chosen["method"] in ("first order", "nominal")
    assert data["robust_parameters"] == (["k"] if chosen["method"] == "first order" else [])
    assert [r["method"] for r in data["spec"]["runners_up"]] == [{"first order": "nominal"}.get(
        chosen["method"], "first order")]
    assert f"chosen: {chosen['method']}" in capsys.readouterr().out


@pytest.mark.parametrize("duration, max_energy, met", [
    (3.75, 3e-5, True),   # the minimax plan at 3.75 s reaches 2.46e-5
    (3.75, 1e-5, False),  # ... and no better: spec mode says so, with the best worst case reached
])
def test_spec_at_a_fixed_duration_gives_the_most_robust_plan(fj, duration, max_energy, met):
    spec = Spec("k", 0.7, 1.3, max_energy, 2.5)
    res = search(SpecTask(fj, FJ_START, FJ_GOAL, fj.parameter_values(), spec), duration=duration)
    assert res.success is met
    if met:
        assert res.plan.duration == duration and res.plan.worst_energy <= max_energy
        assert res.method.name == "worst case"
    else:
        assert res.plan is None and "leaves a worst residual energy of 2.46" in res.message


def test_spec_cli_at_a_fixed_duration_fails_with_exit_1(tmp_path, capsys):
    out = tmp_path / "p.json"
    rc = main(["plan", "config/flexible_joint.yaml", "--spec-param", "k", "--spec-range", "0.7:1.3",
               "--spec-max-energy", "1e-5", "--effort-limit", "2.5", "--duration", "3.75", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and "spec not met" in err and "worst residual energy of 2.46" in err
    assert json.loads(out.read_text())["success"] is False


# --- the runners-up's worker processes -----------------------------------------------------------------------
CRANE_FILE = str(__import__("pathlib").Path(__file__).resolve().parents[2] / "models" / "gantry_crane.py")


@pytest.mark.parametrize("ref", ["flexible_joint", CRANE_FILE])
def test_a_model_crosses_to_a_worker_by_reference(ref):
    from robust_planner.models import get_model
    from robust_planner.methods.spec import _portable, _resolve_model

    model = get_model(ref)
    portable = _portable(model)
    assert portable[0] == "model-ref" and portable[1] == model.source.ref
    assert _resolve_model(portable) is model  # the same load (and, in a worker, the same file)


def test_a_model_file_changed_during_the_search_is_refused():
    from robust_planner.errors import ModelError
    from robust_planner.models import get_model
    from robust_planner.methods.spec import _portable, _resolve_model

    kind, ref, _ = _portable(get_model(CRANE_FILE))
    with pytest.raises(ModelError, match=r"gantry_crane.py changed while the spec search ran"):
        _resolve_model((kind, ref, "0" * 64))


@pytest.mark.parametrize("change", [dict(source=None), dict(name="modified copy")],
                         ids=["built in code", "modified copy"])
def test_a_model_not_as_loaded_crosses_by_value(fj, change):
    import dataclasses

    from robust_planner.methods.spec import _portable, _resolve_model

    other = dataclasses.replace(fj, **change)  # replace keeps the source: the copy must not be loaded anew
    assert _portable(other) is other and _resolve_model(other) is other


@pytest.mark.slow
def test_workers_are_not_forks_of_the_calling_process():
    """Forking a process with other threads (a ROS node's DDS threads) can deadlock the child: the workers come
    from a single-threaded fork server instead."""
    import os

    from robust_planner.methods.spec import _start_workers

    with _start_workers().Pool(1) as pool:
        assert pool.apply(os.getppid) != os.getpid()
