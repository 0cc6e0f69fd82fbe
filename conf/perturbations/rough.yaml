# A stretch of rough ground: small steps with seeded random heights.
rough:
  enabled: true  # use this perturbation (false: its options are kept, it stays off)
  start_x: 3.0  # m, where the rough stretch begins
  length: 2.0  # m, length of the rough stretch (flat again after it)
  step_length: 0.1  # m, length of each level of the stretch
  max_height: 0.01  # m, each level is drawn uniformly in [-max_height, max_height]
