# The cost term effort (mean squared joint torque, N² m²), added with +cost.terms.effort.weight=<w>.
effort:
  weight: 0.01  # w_effort: weight of the mean squared joint torque in the cost
