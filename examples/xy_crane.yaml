# Example: an XY gantry crane (examples/xy_crane.py), two driven carts, the load on a rope swinging in two
# directions. Both carts move together, 1 m and 0.5 m, robust to the rope length L, with an effort limit
# and the carts' velocity limits (joint_limits below). Try:
#   robust-planner plan examples/xy_crane.yaml --duration auto --out xy.json
#   robust-planner plan examples/xy_crane.yaml --spec-param L --spec-range 0.8:1.2 --spec-max-energy 1e-4 \
#       --duration auto --out xy_spec.json
#   robust-planner compare examples/xy_crane.yaml --param L --range 0.8:1.2:5 --out cmp
planner_node:
  ros__parameters:
    goal_positions: [1.0, 0.5, 0.0, 0.0]   # cart_x 1 m, cart_y 0.5 m, the load hanging still
    duration: "4.0"
    robust_parameters: "L"
    effort_limit: 3.0                      # |Fx|, |Fy| <= 3 N
    sample_period: 0.004
/**:
  ros__parameters:
    model: xy_crane.py
    model_parameters:
      Mx: 1.0    # trolley, kg
      My: 2.0    # bridge with the trolley, kg
      m: 0.5     # load, kg
      L: 1.0     # rope, m
    joint_names: [cart_x, cart_y, swing_x, swing_y]
    start_positions: [0.0, 0.0, 0.0, 0.0]  # m, m, rad, rad
    joint_limits:
      cart_x:
        has_velocity_limits: true
        max_velocity: 0.5                  # m/s
      cart_y:
        has_velocity_limits: true
        max_velocity: 0.3                  # m/s
