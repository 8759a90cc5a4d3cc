# Paper section IV: nonlinear flexible joint, 0.1 rad to 0 rad.
# Same file for `robust-planner plan` and for the ROS nodes (--params-file).
planner_node:
  ros__parameters:
    model: flexible_joint
    model_parameters:
      J1: 1.0        # motor inertia, kg m^2
      J2: 1.0        # link inertia, kg m^2
      k: 1.0         # spring stiffness, N m/rad (spring torque k (dq + dq^3))
    joint_names: [motor, link]
    start_positions: [0.1]   # rad, motor and link together
    goal_positions: [0.0]
    duration: "2.0"          # s, or "auto"
    robust_parameters: ""    # comma-separated, e.g. "k"; "" = nominal plan
    effort_limit: 0.0        # N m, 0 = no limit (paper: 2.5)
    smoothing_nu: 1.0e-9     # eq. 29 smoothing
    sample_period: 0.004     # s
    publish_effort: false
