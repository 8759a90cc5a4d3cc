# Paper section III: mass on a hardening spring, q from 1 m to 0, tf = 2 s.
planner_node:
  ros__parameters:
    model: mass_spring
    model_parameters:
      m: 1.0         # kg
      k: 1.0         # N/m (spring force k (q + q^3))
    joint_names: [mass]
    start_positions: [1.0]
    goal_positions: [0.0]
    duration: "2.0"
    robust_parameters: ""
    effort_limit: 0.0
    smoothing_nu: 1.0e-9
    sample_period: 0.004
    publish_effort: false
