# A ground step up (or down, negative height) across the robot's path.
step:
  height: 0.02  # m, the ground beyond x rises by this (negative: a step down)
  x: 3.0  # m, where the step's edge lies (the robot starts at x = 0)
