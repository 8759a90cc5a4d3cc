# Paper section IV: nonlinear flexible joint, 0.1 rad to 0 rad.
# One file for `robust-planner plan` and for every node (--params-file), as in any ROS 2 deployment:
# a node's own section, and `/**` for what every node shares. The two share no key, and `/**` comes last:
# rcl applies the sections in the order it first met their names, and `-p NAME:=VALUE` on the command
# line joins `/**`, so it wins over this file only when `/**` is met after the node's own section.
planner_node:
  ros__parameters:
    goal_positions: [0.0]
    duration: "2.0"          # s, or "auto" (needs effort_limit)
    robust_parameters: ""    # comma-separated, e.g. "k"; "" = nominal plan
    effort_limit: 0.0        # N m, 0 = no limit (paper: 2.5)
    smoothing_nu: 1.0e-9     # eq. 29 smoothing
    sample_period: 0.004     # s
    publish_effort: false    # true for an effort-interface controller (the plant's torque mode)
plant_node:
  ros__parameters:
    mode: position           # executes positions (the planner's default); torque needs publish_effort: true
    settle_time: 10.0        # s
/**:
  ros__parameters:
    model: flexible_joint
    model_parameters:
      J1: 1.0        # motor inertia, kg m^2
      J2: 1.0        # link inertia, kg m^2
      k: 1.0         # spring stiffness, N m/rad (spring torque k (dq + dq^3)); the plant's true value
    joint_names: [motor, link]
    start_positions: [0.1]   # rad, motor and link together (planner: start_from parameter; plant: its start)
