"""ros2 launch robust_planner robust_planner.launch.py [config:=FILE] [model:=MODEL] [plant_k:=1.3] [mode:=torque]

For users with a ROS 2 install (ros2 launch). Without one, use `robust-planner demo`.
Set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of your own before launching.

Your own model: `config:=/path/crane.yaml model:=/path/crane.py` (the planner takes its model from the
config, where a relative path is relative to that file; the simulated plant takes `model`).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("robust_planner"), "config", "flexible_joint.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("config", default_value=config, description="planner parameter file"),
        DeclareLaunchArgument("model", default_value="flexible_joint",
                              description="model of the simulated plant (built-in name, module or .py file)"),
        DeclareLaunchArgument("plant_k", default_value="1.3", description="true stiffness of the simulated plant"),
        DeclareLaunchArgument("mode", default_value="torque", description="plant execution: torque or position"),
        Node(package="robust_planner", executable="planner_node", name="planner_node",
             # effort only for the torque-mode plant (an effort-interface controller): a position-interface
             # controller rejects trajectories that carry effort
             parameters=[LaunchConfiguration("config"), {
                 "publish_effort": PythonExpression(["'", LaunchConfiguration("mode"), "' == 'torque'"]),
                 "effort_limit": 2.5}]),
        Node(package="robust_planner", executable="plant_node", name="plant_node",
             parameters=[{"model": LaunchConfiguration("model"),
                          "model_parameters.k": LaunchConfiguration("plant_k"),
                          "mode": LaunchConfiguration("mode")}]),
    ])
