# Early touchdown (S3 C): contact while the knee extends flexes it and switches the hip off.
etd:
  enabled: true  # use this reflex
  extra_knee_flexion: 5.0  # deg of knee flexion added until the next phase wrap
  disable_hip: true  # switch the leg's hip motor off until the next phase wrap
  margin: 0.0  # rad before the desired touchdown window in which contact counts as on time
  window_start: 0.5  # share of the knee window (onset to touchdown) before which contact is ignored
