# A ground step up (or down, negative height) across the robot's path.
step:
  enabled: true  # use this perturbation (false: its options are kept, it stays off)
  height: 0.02  # m, the ground beyond x rises by this (negative: a step down)
  x: 3.0  # m, where the step's edge lies (the robot starts at x = 0)
