# A user's own model file and its ros2_control joint limits, named relative to this config file.
planner_node:
  ros__parameters:
    model: belt_drive_model.py
    joint_names: [motor, load]
    start_positions: [0.0]
    goal_positions: [0.2]
    duration: "1.8"
    robust_parameters: "k"
    effort_limit: 0.0
    joint_limits_file: belt_drive_limits.yaml
    sample_period: 0.004
