# @package _global_
# The paper's hardware rollouts (III-F, Fig. 5b) on the twin: Morti with the rig's calibrated
# non-idealities (robot=morti_rig) at Table S6's hardware parameters, rolled out at seeds 0-9
# (the seed draws the contact losses). Run: `morti-lab experiment=paper_hardware`; it prints
# each weighted term's mean ± sd over the seeds (docs/sim2real.md).
defaults:
  - override /task: rollout  # the rollouts of task.seeds, one after another
  - override /robot: morti_rig  # Morti with the rig's non-idealities (conf/robot/morti_rig.yaml)

task:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]  # the paper's 10 hardware rollouts
  write_trace: false  # result.json per seed; summary.csv at a sweep's root

params:  # Table S6, hardware column
  hip_offset: -0.45  # Θ_hipOffset, deg
  hip_amplitude: 15.0  # Θ_hipAmplitude, deg
  knee_amplitude: 30.0  # Θ_kneeAmplitude, deg
  knee_phase_shift: 0.08  # δ_φ,knee; printed 0.8 rad, outside the table's ±0.2π: read as 0.08 (docs/sim2real.md)
  overswing: 0.11  # δ_overSwing, rad
  duty_factor_front: 0.55  # D_front
  duty_factor_hind: 0.55  # D_hind
