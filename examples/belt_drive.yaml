# Example: a damped two-mass belt drive (examples/belt_drive.py), 0.2 m in 1.8 s, robust to the belt's
# stiffness. Try:
#   robust-planner plan examples/belt_drive.yaml --out belt.json
#   robust-planner compare examples/belt_drive.yaml --param zeta --range 0.075:0.15:7 --out cmp
#   robust-planner plan examples/belt_drive.yaml --spec-param zeta --spec-range 0.075:0.15 \
#       --spec-max-energy 1e-6 --duration auto --effort-limit 4 --out belt_spec.json
planner_node:
  ros__parameters:
    goal_positions: [0.2]
    duration: "1.8"
    robust_parameters: "k"
    effort_limit: 0.0
    sample_period: 0.004
/**:
  ros__parameters:
    model: belt_drive.py
    model_parameters:
      m1: 0.5      # motor-side mass, kg
      m2: 1.5      # load, kg
      k: 40.0      # belt stiffness, N/m
      zeta: 0.1    # belt damping ratio (c = 2 zeta sqrt(k m1 m2 / (m1 + m2)))
    joint_names: [motor, load]
    start_positions: [0.0]
