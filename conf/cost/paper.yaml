# The paper's cost (S24) with the weights of Table S3; formulas in docs/cost.md.
failure_penalty: 100.0  # cost of a fall during entrainment, of backward motion or divergence (S4)
failure:
  max_pitch_deg: 60.0  # a fall: |body pitch| beyond this, deg (hardware never passed 30°)
  min_height_m: ${robot.reference.fall_height_m}  # a fall: body height z below this, m; the robot's (Morti: 0.15, ~40% of its 0.37 m standing height)
  min_distance_m: 0.1  # backward motion: evaluated x at or below this, m (9/x > 100 below 0.09 m)
  max_roll_deg: 45.0  # a fall on a free mount: |body roll| beyond this, deg (a rail holds the roll at 0)
terms:
  feedback:
    weight: 6.0  # w_feedback: neuroelastic activity (S18)
    reflexes: null  # reflexes whose activity counts (trace reflex_<name>_<leg>); null: every one the trace records
    reflex_weights: {}  # factor per reflex in the sum (default 1), e.g. {ltd: 0.5}
  distance:
    weight: 9.0  # w_distance: 1/x_body (S19)
    origin: start  # x_body from where the rollout started (S19, "body position") or from the evaluated window's start (window)
  periodicity:
    weight: 2.0  # w_periodicity (S21-S23)
    max_harmonic: 2  # pitch oscillating up to this many times per stride counts as periodic
    min_correlation: 0.5  # autocorrelation maxima below this are not pitch periods
    flat_range_deg: 0.1  # a detrended pitch range below this (deg) is a still body: J = 0
  contact:
    weight: 0.5  # w_contact (S20)
    nominal_switches: 2.0  # contact switches per stride of a clean step: touchdown and toe-off
  pitch:
    weight: 11.459155902616464  # w_pitch = 180°/(5π): pitch range in rad weighted as degrees/5
mount_terms:  # terms a mount adds to `terms` (docs/robots.md): only a free body rolls and drifts sideways
  free:
    roll:
      weight: 11.459155902616464  # w_roll = w_pitch: roll range in rad weighted as degrees/5
    lateral:
      weight: 3.0  # w_lateral: sideways drift per metre walked (a drift of 1 m in 3 m walked costs 1)
