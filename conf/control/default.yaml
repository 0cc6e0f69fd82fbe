# CPG network constants, smooth transitions (S13) and joint PID loops (S14-S15); see docs/cpg.md.
control_hz: 500.0  # CPG and control loop rate, Hz
coupling_gain: 2.0  # α_dyn (S2, Table S5): coupling strength of the oscillator network, 1/s
knee_transition: 12.0  # β (S9-S12): knee flexion/extension sigmoids' time constant T = W/(2β)
knee_lead: 0.125  # share of the knee window W from its onset to the flexion sigmoid's centre, and from the extension sigmoid's centre to touchdown (docs/cpg.md)
smoothing:  # conversion rates α_m of S13 (Table S5), 1/s: a step reaches 95 % after 3/α s
  hip_offset: 4.0  # α_hipOffset
  hip_amplitude: 4.0  # α_hipAmplitude
  knee_amplitude: 4.0  # α_kneeAmplitude
  knee_offset: 4.0  # α_kneeOffset (not in Table S5: the rate of the other knee angles)
  knee_phase_shift: 4.0  # α_φ,knee
  overswing: 4.0  # α_overSwing
  duty_factor: 3.0  # α_DutyFactor
  frequency: 1.0  # α_f
  phase_difference: 1.0  # α_phaseDifference: gait changes
initial:  # parameter values at reset, ramped to params.* by S13; null: start at the target
  hip_offset: null  # deg
  hip_amplitude: 0.0  # deg: start from standing still
  knee_amplitude: 0.0  # deg: start from standing still
  knee_offset: null  # deg
  knee_phase_shift: null  # δ_φ,knee
  overswing: null  # rad
  duty_factor: null  # D, both leg pairs
  frequency: 0.0  # Hz: start from standing still
hip_pid:  # hip position loop (S14), gains at the joint; current = gain/(k_t·i_gear)
  kp: 15.0  # N m/rad (docs/robot.md, model log 7: measured against 10, 20 and 30)
  ki: 0.0  # N m/(rad s)
  kd: 0.8  # N m s/rad: about critical damping of the swinging leg
  integral_limit: 0.2  # rad·s: anti-windup bound of the error integral
knee_pid:  # knee position loop (S15) plus the knee-spring feed-forward, gains at the joint
  kp: 15.0  # N m/rad
  ki: 0.0  # N m/(rad s)
  kd: 0.4  # N m s/rad (docs/robot.md, model log 8: measured against 0.2 and 0.55)
  integral_limit: 0.2  # rad·s: anti-windup bound of the error integral
knee_flex_only: true  # clip the knee current to >= 0: the cable drive can only flex the knee
engine: compiled  # the control tick: compiled (numba, one call per tick) or python (the readable reference); docs/rollout.md
