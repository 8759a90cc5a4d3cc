"""The exception hierarchy: every error raised on purpose is a PlannerError and the built-in that describes it."""
import pytest

import robust_planner
from robust_planner import errors


@pytest.mark.parametrize("cls, builtin", [
    (errors.ModelError, ValueError), (errors.ConfigError, ValueError), (errors.PlanInputError, ValueError),
    (errors.InfeasibleError, RuntimeError), (errors.PlanFileError, OSError), (errors.BagError, OSError),
])
def test_each_error_is_caught_as_planner_error_and_as_its_builtin(cls, builtin):
    for catch in (errors.PlannerError, builtin):
        with pytest.raises(catch, match="what went wrong"):
            raise cls("what went wrong")


def test_the_package_exports_the_errors_callers_catch():
    assert set(robust_planner.__all__) <= set(errors.__all__)
    assert all(getattr(robust_planner, n) is getattr(errors, n) for n in robust_planner.__all__)
