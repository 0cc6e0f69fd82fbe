# System identification (docs/robot.md, Calibration): fit the free robot keys of the
# `calibration` group at fixed CPG parameters to a target. Resume: task.resume=<run dir>
name: calibrate
target: paper  # a target of `targets` below, or a rollout's run directory
weights: {}  # feature -> weight in the error (default: the target's, else 1), e.g. {term_contact: 0.5}
params_file: null  # a best_params.yaml for the fixed CPG parameters (default: params.*, Table S6)
rollouts: 60  # budget: rollouts in all, the random ones included
initial_random: 12  # random rollouts before the optimiser's model is used
evaluator: calibration  # the registered evaluator (kind evaluator) run for each rollout
rollout_timeout_s: 300.0  # wall-clock limit of one rollout, s (null: none); over it: failed
resume: null  # run directory of a stopped calibration to continue (its stored config is used)
# Targets given by their numbers (docs/sim2real.md); add one with +task.targets.<name>={...}.
# Each: about; features (feature -> wanted value, or {mean, sd}: the sd is the tolerance);
# weights (feature -> weight, default 1); params (the CPG parameters it was measured at; they
# replace params.*); calibration (the calibration group's option whose free keys fit it; null:
# the run's); seeds (rollouts per point, seeds seed, seed+1, ...: their features are averaged).
targets:
  paper:
    about: the weighted terms of the paper's simulated optimum (Results, Fig. 5b; they sum to 2.63 against 2.59)
    features: {term_distance: 1.67, term_pitch: 0.80, term_feedback: 0.13, term_contact: 0.03, term_periodicity: 0.0}
    weights: {}
    params: {}  # the run's params.* (Morti's default: Table S6's simulation column)
    calibration: null  # the run's calibration group (default: morti, the model's own keys)
    seeds: 1
  paper_hardware:
    about: the weighted terms of the paper's 10 hardware rollouts, mean ± sd (III-F, Fig. 5b), at Table S6's hardware parameters
    features:
      term_distance: {mean: 2.13, sd: 0.36}
      term_feedback: {mean: 0.43, sd: 0.06}
      term_pitch: {mean: 0.85, sd: 0.22}
      term_periodicity: {mean: 0.15, sd: 0.33}
      term_contact: {mean: 0.12, sd: 0.09}
    weights: {}
    params:  # Table S6, hardware column
      hip_offset: -0.45  # deg
      hip_amplitude: 15.0  # deg
      knee_amplitude: 30.0  # deg
      knee_phase_shift: 0.08  # printed 0.8 rad, outside the table's own range ±0.2π: read as 0.08 (docs/sim2real.md)
      overswing: 0.11  # rad
      duty_factor_front: 0.55
      duty_factor_hind: 0.55
    calibration: rig  # the rig's non-idealities; the ideal model stays as it is
    seeds: 2  # the contact loss is random: the mean of two seeded rollouts per point
