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
  frequency: ${robot.control.start_frequency}  # Hz: the robot's (Morti: 0, start from standing still)
hip_pid:  # hip position loop (S14), gains at the joint; current = gain/(k_t·i_gear); the robot's (robot.control)
  kp: ${robot.control.hip_pid.kp}  # N m/rad
  ki: ${robot.control.hip_pid.ki}  # N m/(rad s)
  kd: ${robot.control.hip_pid.kd}  # N m s/rad
  integral_limit: ${robot.control.hip_pid.integral_limit}  # rad·s: anti-windup bound of the error integral
knee_pid:  # knee position loop (S15) plus the knee-spring feed-forward, gains at the joint; the robot's
  kp: ${robot.control.knee_pid.kp}  # N m/rad
  ki: ${robot.control.knee_pid.ki}  # N m/(rad s)
  kd: ${robot.control.knee_pid.kd}  # N m s/rad
  integral_limit: ${robot.control.knee_pid.integral_limit}  # rad·s: anti-windup bound of the error integral
knee_flex_only: ${robot.control.knee_flex_only}  # clip the knee current to >= 0 (Morti's cable drive can only flex the knee)
engine: compiled  # the control tick: compiled (numba, one call per tick) or python (the readable reference); docs/rollout.md
