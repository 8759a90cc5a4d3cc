# Example: a double-pendulum gantry crane (examples/double_pendulum_crane.py), the cart 1 m in 5 s,
# robust to the payload's rope length L2. Try:
#   robust-planner plan examples/double_pendulum_crane.yaml --out crane2.json
#   robust-planner compare examples/double_pendulum_crane.yaml --param L2 --range 0.4:0.6:5 --out cmp
planner_node:
  ros__parameters:
    goal_positions: [1.0, 0.0, 0.0]   # cart 1 m further, hook and payload hanging still
    duration: "5.0"
    robust_parameters: "L2"
    effort_limit: 0.0
    sample_period: 0.004
/**:
  ros__parameters:
    model: double_pendulum_crane.py
    model_parameters:
      M: 1.0     # cart, kg
      m1: 0.2    # hook, kg
      m2: 0.5    # payload, kg
      L1: 1.0    # upper rope, m
      L2: 0.5    # lower rope, m
    joint_names: [cart, hook, payload]
    start_positions: [0.0, 0.0, 0.0]  # m, rad, rad
