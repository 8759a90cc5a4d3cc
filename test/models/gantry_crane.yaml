# A user's own model file, named relative to this config file.
planner_node:
  ros__parameters:
    model: gantry_crane.py
    joint_names: [cart, rope]
    start_positions: [0.0, 0.0]   # m, rad
    goal_positions: [1.0, 0.0]    # cart 1 m further, load hanging still
    duration: "4.0"
    robust_parameters: ""
    effort_limit: 0.0
    sample_period: 0.004
