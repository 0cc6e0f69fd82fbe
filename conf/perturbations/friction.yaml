# A patch of low friction across the robot's path.
friction:
  enabled: true  # use this perturbation (false: its options are kept, it stays off)
  coefficient: 0.2  # sliding friction of the domes on the patch (elsewhere robot.foot.friction)
  start_x: 3.0  # m, where the patch begins
  end_x: 4.0  # m, where it ends
