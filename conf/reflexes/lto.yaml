# Late toe-off (S3 B): contact past the desired toe-off is measured; deceleration off (paper).
lto:
  enabled: true  # use this reflex
  decelerate: false  # also slow the phase (S17) while the foot stays down
  decay: 0.95  # δ_decay of that deceleration
  margin: 0.0  # rad past the desired toe-off before lasting contact counts as late
