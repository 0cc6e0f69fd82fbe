# The paper's cost (S24) with the weights of Table S3.
failure_penalty: 100.0  # cost of a fall before the end of entrainment, or of backward motion (S4)
terms:
  feedback:
    weight: 6.0  # w_feedback: neuroelastic activity (S18)
  distance:
    weight: 9.0  # w_distance: 1/x (S19)
  periodicity:
    weight: 2.0  # w_periodicity (S21-S23)
  contact:
    weight: 0.5  # w_contact (S20)
  pitch:
    weight: 11.459155902616464  # w_pitch = 180°/(5π): pitch range in rad weighted as degrees/5
