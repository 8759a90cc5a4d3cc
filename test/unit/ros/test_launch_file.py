"""launch/robust_planner.launch.py without a ROS 2 install: launch and launch_ros stood in for by records."""
import importlib.util
import sys
import types
from pathlib import Path

import pytest

LAUNCH = Path(__file__).resolve().parents[3] / "launch" / "robust_planner.launch.py"


@pytest.fixture
def launch_file(monkeypatch):
    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]

    fakes = {
        "ament_index_python": types.ModuleType("ament_index_python"),
        "ament_index_python.packages": types.SimpleNamespace(get_package_share_directory=lambda pkg: f"/share/{pkg}"),
        "launch": types.SimpleNamespace(LaunchDescription=list),
        "launch.actions": types.SimpleNamespace(DeclareLaunchArgument=lambda name, **kw: (name, kw["default_value"]),
                                                OpaqueFunction=lambda function: function),
        "launch.substitutions": types.SimpleNamespace(LaunchConfiguration=LaunchConfiguration),
        "launch_ros.actions": types.SimpleNamespace(Node=lambda **kw: kw),
        "launch_ros": types.ModuleType("launch_ros"),
    }
    for name, module in fakes.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("robust_planner_launch", LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(module, **args):
    described = module.generate_launch_description()
    context = {name: default for name, default in described[:-1]}
    context.update(args)
    planner, plant = described[-1](context)
    return planner, plant


@pytest.mark.parametrize("args, planner_model, effort, plant_mode", [
    ({}, None, True, "torque"),  # the config's model (flexible_joint), torques as effort
    ({"mode": "position"}, "flexible_joint_position", False, "position"),  # a position drive
    ({"mode": "position", "planner_model": "/m/crane_position.py"}, "/m/crane_position.py", False, "position"),
])
def test_the_mode_picks_the_planner_model_and_what_is_published(launch_file, args, planner_model, effort, plant_mode):
    planner, plant = _run(launch_file, **args)
    config, overrides = planner["parameters"]
    assert config == "/share/robust_planner/config/flexible_joint.yaml"
    assert overrides.get("model") == planner_model and overrides["publish_effort"] is effort
    assert plant["parameters"][0]["mode"] == plant_mode


def test_plant_k_is_a_double_even_when_typed_as_an_integer(launch_file):
    _, plant = _run(launch_file, plant_k="2")
    assert plant["parameters"][0]["model_parameters.k"] == 2.0


def test_an_unknown_mode_is_refused(launch_file):
    with pytest.raises(RuntimeError, match="mode must be torque or position, got 'velocity'"):
        _run(launch_file, mode="velocity")
