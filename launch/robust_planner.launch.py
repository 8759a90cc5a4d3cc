"""ros2 launch robust_planner robust_planner.launch.py [config:=FILE] [model:=MODEL] [plant_k:=1.3] [mode:=torque]

For users with a ROS 2 install (ros2 launch). Without one, use `robust-planner demo`.
The nodes use your ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE, as every ROS 2 node does.

`mode:=torque` (the default) plans motor torques with the config's model and publishes them as effort;
`mode:=position` plans for a position drive (the built-in `flexible_joint_position`, whose input is the motor
acceleration, unless `planner_model:=...` names another) and publishes positions only, as a
position-interface controller takes them. The simulated plant is `model` (the torque-driven flexible joint
by default) with stiffness `plant_k`, executing in `mode`.

Your own model: `config:=/path/crane.yaml model:=/path/crane.py` (the planner takes its model from the
config, where a relative path is relative to that file; the simulated plant takes `model`).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context):
    arg = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    mode = arg("mode")
    if mode not in ("torque", "position"):
        raise RuntimeError(f"mode must be torque or position, got {mode!r}")
    planner = {"publish_effort": mode == "torque", "effort_limit": 2.5}
    planner_model = arg("planner_model") or ("flexible_joint_position" if mode == "position" else "")
    if planner_model:
        planner["model"] = planner_model
    return [
        Node(package="robust_planner", executable="planner_node", name="planner_node",
             parameters=[arg("config"), planner]),
        Node(package="robust_planner", executable="plant_node", name="plant_node",
             parameters=[{"model": arg("model"), "model_parameters.k": float(arg("plant_k")), "mode": mode}]),
    ]


def generate_launch_description():
    config = os.path.join(get_package_share_directory("robust_planner"), "config", "flexible_joint.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("config", default_value=config, description="parameter file (every node's)"),
        DeclareLaunchArgument("model", default_value="flexible_joint",
                              description="model of the simulated plant (built-in name, module or .py file)"),
        DeclareLaunchArgument("planner_model", default_value="",
                              description="the planner's model, if not the config's (mode:=position: "
                                          "flexible_joint_position)"),
        DeclareLaunchArgument("plant_k", default_value="1.3", description="true stiffness of the simulated plant"),
        DeclareLaunchArgument("mode", default_value="torque", description="plant execution: torque or position"),
        OpaqueFunction(function=_nodes),
    ])
