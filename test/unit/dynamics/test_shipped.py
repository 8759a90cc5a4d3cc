"""The shipped derived systems: one per built-in request, equal to what the generators emit under GENERATOR_VERSION, so that a fresh machine plans a built-in without symbolic work."""
import json
import os
import subprocess
import sys
import pytest
from robust_planner.dynamics import derived_cache
from robust_planner.models import get_model


def test_the_shipped_entries_are_current():
    """The built-ins' systems ship with the package, one entry per request of BUILTIN_REQUESTS."""
    from robust_planner.dynamics.derived_cache import SHIPPED
    from robust_planner.dynamics.shipped import shipped_keys

    wanted = shipped_keys()
    missing = [v for k, v in wanted.items() if not (SHIPPED / f"{k}.json").exists()]
    stale = [p.name for p in SHIPPED.glob("*.json") if p.stem not in wanted]
    assert not missing and not stale, (
        f"shipped derived code is stale (missing {missing[:3]}..., stale {stale[:3]}...): run "
        "`python -m robust_planner.dynamics.shipped` and commit robust_planner/dynamics/derived/")


@pytest.mark.parametrize("name, terms, constrained", [
    ("flexible_joint", (), False),
    ("flexible_joint", ("k",), True),
    ("mass_spring", ("k", "m"), True),
])
def test_the_generators_emit_the_shipped_code_under_their_version(name, terms, constrained):
    """The key holds GENERATOR_VERSION, not the generators' text: code generated now must equal what shipped."""
    from robust_planner.dynamics.derived_cache import SHIPPED
    from robust_planner.dynamics.shipped import sources_of

    digest = derived_cache.key(get_model(name), terms, constrained)
    shipped = json.loads((SHIPPED / f"{digest}.json").read_text())["sources"]
    assert sources_of(name, terms, constrained) == shipped, (
        "the generators emit other code than the shipped entries: raise derived_cache.GENERATOR_VERSION and run "
        "`python -m robust_planner.dynamics.shipped`")


@pytest.mark.slow
def test_a_built_in_plans_without_symbolic_work_on_an_empty_cache(tmp_path):
    code = ("from robust_planner.dynamics import pmp\ncalls = []\norig = pmp.generate\n"
            "pmp.generate = lambda *a: calls.append(1) or orig(*a)\n"
            "from robust_planner.models import get_model\nfrom robust_planner.methods.planning import PlanRequest, plan\n"
            "r = plan(PlanRequest(get_model('flexible_joint'), [0.1, 0.1, 0, 0], [0, 0, 0, 0], 3.75, ('k',), 2.5))\n"
            "print(len(calls), r.success)")
    env = dict(os.environ, ROBUST_PLANNER_CACHE_DIR=str(tmp_path / "empty"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert out.split() == ["0", "True"]
