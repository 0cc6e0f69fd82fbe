# Early toe-off (S3 D): contact lost after mid-stance re-times the knee flexion from that moment.
eto:
  enabled: true  # use this reflex
  retime_knee: true  # recompute φ_kneeShift (S7) from the time of the early toe-off
  margin: 0.0  # rad before the desired toe-off in which losing contact is on time
  earliest: 1.5707963267948966  # rad of stance (π/2: leg below the hip): earlier losses ignored
