# ros2_control joint_limits.yaml of the belt drive (the stretch is the model's limit expression)
joint_limits:
  motor:
    has_velocity_limits: true
    max_velocity: 0.2
    has_effort_limits: true
    max_effort: 2.0
    has_acceleration_limits: false
  stretch:
    has_position_limits: true
    min_position: -0.015
    max_position: 0.015
