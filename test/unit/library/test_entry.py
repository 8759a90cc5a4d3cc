"""Library entries (robust_planner.library.entry): content addresses, tasks that carry their model file, and a
worker's result; planned for real (the mass on a spring, nominal, 2 s: well under a second)."""
import json
import shutil
from pathlib import Path

import pytest

from robust_planner.files.config import load_config
from robust_planner.library.entry import entry_key, plan_entry, signature, task_of

ROOT = Path(__file__).resolve().parents[3]
MS = ROOT / "config" / "mass_spring.yaml"


@pytest.fixture(scope="module")
def cfg():
    return load_config(MS)


@pytest.mark.parametrize("change, same_key, same_signature", [
    ({}, True, True),
    ({"start_from": "measured", "start_delay": 1.0, "publish_effort": True}, True, True),  # how a node runs it
    ({"start_positions": [0.5]}, False, True),  # another move, the same kind of request
    ({"sample_period": 0.001}, False, True),
    ({"model_parameters": {"m": 1.0, "k": 1.2}}, False, False),
    ({"robust_parameters": "k"}, False, False),
    ({"duration": 2.5}, False, False),
])
def test_what_decides_the_key(cfg, change, same_key, same_signature):
    other = cfg.with_(**change) if change else cfg
    assert (entry_key(other) == entry_key(cfg)) is same_key
    assert (signature(other) == signature(cfg)) is same_signature


def test_a_task_is_plain_data_and_plans_as_the_configuration_does(cfg):
    task = task_of(cfg, entry_key(cfg), "far>zero")
    assert json.loads(json.dumps(task)) == task and task["model_file"] is None
    out = plan_entry(task)
    direct = cfg.plan(warm_start=False)
    assert out["success"] and out["status"] == 0 and out["key"] == task["key"]
    assert out["tf"] == direct.duration and out["cost"] == pytest.approx(direct.cost, rel=1e-12)
    assert out["plan"]["states"] == json.loads(json.dumps(out["plan"]))["states"]
    assert out["csv"].splitlines()[0] == "t,mass_position,mass_velocity,mass_acceleration,mass_effort"


def test_a_model_file_travels_with_its_task(tmp_path):
    src = tmp_path / "user" / "belt_drive.py"
    src.parent.mkdir()
    shutil.copy(ROOT / "examples" / "belt_drive.py", src)
    cfg = load_config(ROOT / "examples" / "belt_drive.yaml").with_(model=str(src))
    task = task_of(cfg, entry_key(cfg), "e")
    assert task["model_file"]["name"] == "belt_drive.py" and "MODEL" in task["model_file"]["text"]
    src.unlink()  # the worker has no access to the user's folder
    out = plan_entry(task)
    assert out["success"], out["message"]
    assert out["plan"]["model_source"]["sha256"] == task["model_file"]["sha256"]


@pytest.mark.parametrize("damage, match", [
    (lambda t: t["model_file"].update(text=t["model_file"]["text"] + "\n# edited"), "does not match its SHA-256"),
    (lambda t: t["model_file"].update(text="raise RuntimeError('no license')\n",
                                      sha256=__import__("hashlib").sha256(b"raise RuntimeError('no license')\n").hexdigest()),
     "no license"),
    (lambda t: t["parameters"].update(duration=-1.0), "duration"),
])
def test_a_task_that_fails_on_the_worker_is_a_result_with_its_message(tmp_path, damage, match):
    cfg = load_config(ROOT / "examples" / "belt_drive.yaml")
    task = task_of(cfg, "k", "e")
    damage(task)
    out = plan_entry(task)
    assert not out["success"] and out["status"] in (1, 2) and out["plan"] is None
    assert match in out["message"]
