# The two-link elastic arm (two_link_elastic.py) in a vertical plane: gravity pulls the links, so at rest each
# spring is deflected and each motor holds a torque. Start and goal name the motors only: the links are where
# the model rests with the motors there (derived from the model, not assumed straight).
planner_node:
  ros__parameters:
    goal_positions: [0.5, 0.3]   # rad: motor1, motor2; the links rest below them
    duration: "3.0"
    robust_parameters: ""
    effort_limit: 0.0
    publish_effort: true         # the plant runs in torque mode
plant_node:
  ros__parameters:
    mode: torque
    settle_time: 2.0
/**:
  ros__parameters:
    model: two_link_elastic.py
    model_parameters:
      g: 9.81
    joint_names: [motor1, motor2, link1, link2]
    start_positions: [0.0, 0.0]
