"""Model registry and model definitions."""
from pathlib import Path

import pytest

from robust_planner.errors import ModelError
from robust_planner.models import builtin_models, get_model

HERE = Path(__file__).resolve().parents[2] / "models"


def test_builtin_models_are_listed():
    assert builtin_models() == ["flexible_joint", "flexible_joint_position", "mass_spring"]


@pytest.mark.parametrize(
    "name, n, effort, joints",
    [
        ("mass_spring", 2, "u", ["mass"]),
        ("flexible_joint", 4, "u", ["motor", "link"]),
        ("flexible_joint_position", 4, "a", ["motor", "link"]),
    ],
)
def test_builtin_model_metadata(name, n, effort, joints):
    m = get_model(name)
    assert m.n == n and m.effort_input == effort
    assert [j.name for j in m.joints] == joints
    assert m.actuated_joints[0].name == joints[0]




def test_user_model_file_loads_without_touching_the_solver():
    m = get_model(str(HERE / "linear_oscillator_model.py"))
    assert m.name == "linear_oscillator"


@pytest.mark.parametrize(
    "name, match",
    [
        ("no_such_model", "unknown model 'no_such_model'"),
        ("", "non-empty string"),
        ("/nonexistent/model.py", "does not exist"),
        ("json.decoder", "does not define MODEL"),
        ("not_a_pkg.mod", "cannot import model module"),
    ],
)
def test_bad_model_names(name, match):
    with pytest.raises(ModelError, match=match):
        get_model(name)










