"""The derived-code cache: a second process plans without symbolic work; bad entries are ignored."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robust_planner.dynamics import derived_cache
from robust_planner.models import get_model
from robust_planner.dynamics.pmp import generate, derive
from robust_planner.dynamics.sensitivity import augment

ROOT = Path(__file__).resolve().parents[3]
CRANE = str(ROOT / "test" / "models" / "gantry_crane.py")
PROBE = """
import sys, time
from robust_planner.models import get_model
from robust_planner.dynamics import pmp
calls = []
orig = pmp.generate
pmp.generate = lambda *a: calls.append(1) or orig(*a)
from robust_planner.methods.planning import PlanRequest, plan
m = get_model(sys.argv[1])
t = time.perf_counter()
r = plan(PlanRequest(m, [0, 0, 0, 0], [1, 0, 0, 0], 4.0, ("L",), 2.0))
print(len(calls), r.success, repr(r.cost), time.perf_counter() - t)
"""


def _run(tmp_path, env_dir):
    env = dict(os.environ, ROBUST_PLANNER_CACHE_DIR=str(env_dir))
    out = subprocess.run([sys.executable, "-c", PROBE, CRANE], capture_output=True, text=True, env=env, cwd=tmp_path,
                         check=True).stdout.split()
    return int(out[0]), out[1] == "True", float(out[2]), float(out[3])


@pytest.mark.slow
def test_a_second_process_derives_nothing_and_plans_the_same(tmp_path):
    cache = tmp_path / "cache"
    generated, ok, cost, _ = _run(tmp_path, cache)
    assert ok and generated >= 1 and len(list(cache.glob("*.json"))) == generated
    assert oct(cache.stat().st_mode & 0o777) == "0o700"
    generated2, ok2, cost2, seconds = _run(tmp_path, cache)
    assert ok2 and generated2 == 0 and cost2 == cost  # the same code, the same plan, bit for bit


@pytest.mark.parametrize("damage", ["garbage", "wrong key", "syntax", "group writable"])
@pytest.mark.slow
def test_a_bad_entry_is_derived_again(tmp_path, monkeypatch, damage):
    monkeypatch.setenv("ROBUST_PLANNER_CACHE_DIR", str(tmp_path))
    model = get_model(CRANE)
    digest = derived_cache.key(model, ("L",), False)
    good = generate(augment(model, ("L",)), False)
    derived_cache.store(digest, {n: getattr(good, n).source for n in ("rhs", "jac", "control", "control_free", "F",
                                                                         "F_z", "F_u")}, model.name)
    path = tmp_path / f"{digest}.json"
    data = json.loads(path.read_text())
    if damage == "garbage":
        path.write_bytes(b"\xff\x00 not json")
    elif damage == "wrong key":
        data["key"] = "0" * 64
        path.write_text(json.dumps(data))
    elif damage == "syntax":
        data["sources"]["rhs"] = "def rhs(:"
        path.write_text(json.dumps(data))
    else:
        os.chmod(path, 0o664)
    assert derived_cache.load(digest) is None or damage == "syntax"
    import robust_planner.dynamics.pmp as pmp

    pmp._cache.clear()
    system = derive(model, ("L",), False)
    y = np.random.default_rng(0).normal(size=(system.N * 2, 3))
    p = np.array([1.0, 0.5, 1.0, 9.81])
    np.testing.assert_allclose(system.rhs(y, p, np.array([1.0, 1e-9])), good.rhs(y, p, np.array([1.0, 1e-9])))


@pytest.mark.parametrize("setting", ["", "file"])
def test_an_unusable_folder_turns_the_cache_off(tmp_path, monkeypatch, setting):
    where = tmp_path / "a_file"
    where.write_text("x")
    monkeypatch.setenv("ROBUST_PLANNER_CACHE_DIR", "" if setting == "" else str(where / "sub"))
    derived_cache.store("ab" * 32, {"rhs": "def rhs(): pass"}, "m")  # no error
    assert derived_cache.load("ab" * 32) is None


def test_the_key_follows_the_model_content():
    fj = get_model("flexible_joint")
    assert derived_cache.key(fj, ("k",), True) != derived_cache.key(fj, ("k",), False)
    assert derived_cache.key(fj, ("k",), True) != derived_cache.key(fj, ("J2",), True)
    assert derived_cache.key(fj, ("k",), True) == derived_cache.key(get_model("flexible_joint"), ("k",), True)






