# @package _global_
# What explains the gap between the ideal model and the twin (robot=morti_rig) at Table S6's
# hardware parameters (III-F, Fig. 5b): task=gap rolls out each of the twin's non-idealities
# alone and all but it. Run: `morti-lab experiment=paper_gap` (docs/sim2real.md).
defaults:
  - override /task: gap  # each non-ideality alone and left out, beside the ideal model and the twin
  - override /robot: morti_rig  # Morti with the rig's non-idealities (conf/robot/morti_rig.yaml)

params:  # Table S6, hardware column, as experiment=paper_hardware
  hip_offset: -0.45  # Θ_hipOffset, deg
  hip_amplitude: 15.0  # Θ_hipAmplitude, deg
  knee_amplitude: 30.0  # Θ_kneeAmplitude, deg
  knee_phase_shift: 0.08  # δ_φ,knee; printed 0.8 rad, outside the table's ±0.2π: read as 0.08 (docs/sim2real.md)
  overswing: 0.11  # δ_overSwing, rad
  duty_factor_front: 0.55  # D_front
  duty_factor_hind: 0.55  # D_hind
