# A motion library of the flexible joint: 4 stations (12 ordered moves) x 3 payloads, robust to the spring,
# |u| <= 2.5 N m, each the shortest move under the limit.
#   robust-planner library examples/flexible_joint_library.yaml --out flexible_joint_library
# (any working folder: the config is found beside this file, else among the shipped configs)
config: flexible_joint.yaml
stations:            # rad, motor and link together (a rest state of the flexible joint)
  home: 0.0
  pick: 0.1
  inspect: 0.2
  place: 0.3
moves: all
variants:            # the payload: link inertia J2 (kg m^2)
  light: {J2: 0.8}
  nominal: {J2: 1.0}
  heavy: {J2: 1.2}
request:
  duration: auto     # the shortest under the effort limit
  robust: k          # first-order robust to the spring stiffness
  effort_limit: 2.5  # N m
