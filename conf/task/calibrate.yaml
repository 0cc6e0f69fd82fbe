# System identification (docs/robot.md, Calibration): fit the free robot keys of the
# `calibration` group at fixed CPG parameters to a target. Resume: task.resume=<run dir>
name: calibrate
target: paper  # paper: the weighted terms of the paper's simulated optimum; or a rollout's run directory
weights: {}  # feature -> weight in the error (default 1 each), e.g. {term_contact: 0.5}
params_file: null  # a best_params.yaml for the fixed CPG parameters (default: params.*, Table S6)
rollouts: 60  # budget: rollouts in all, the random ones included
initial_random: 12  # random rollouts before the optimiser's model is used
evaluator: calibration  # the registered evaluator (kind evaluator) run for each rollout
rollout_timeout_s: 300.0  # wall-clock limit of one rollout, s (null: none); over it: failed
resume: null  # run directory of a stopped calibration to continue (its stored config is used)
