# Neuroplastic matching (III-E): Bayesian optimisation of the CPG over rollouts.
# Resume a stopped campaign in its own run directory: morti-lab task.resume=<run dir>
name: campaign
space:  # optimised CPG parameters (params.* names): [low, high] in config units; the robot's box (robot.space; Morti's: Table S6)
  hip_offset: ${robot.space.hip_offset}  # Θ_hipOffset, deg
  hip_amplitude: ${robot.space.hip_amplitude}  # Θ_hipAmplitude, deg
  duty_factor_front: ${robot.space.duty_factor_front}  # D_front
  duty_factor_hind: ${robot.space.duty_factor_hind}  # D_hind
  knee_phase_shift: ${robot.space.knee_phase_shift}  # δ_φ,knee, rad
  overswing: ${robot.space.overswing}  # δ_overSwing, rad
rollouts: 150  # budget: rollouts in all, the random ones included (paper: 150)
initial_random: 15  # random rollouts before the optimiser's model is used (paper: 15)
evaluator: rollout  # the registered evaluator (kind evaluator) run for each rollout
rollout_timeout_s: 300.0  # wall-clock limit of one rollout, s (null: none); over it: failed
resume: null  # run directory of a stopped campaign to continue (its stored config is used)
objectives: [cost]  # journal columns optimised, each minimised (more than one: a Pareto front; needs optimizer=nsga2 or tpe)
maximize: []  # objectives maximised instead (e.g. [distance_m]); each must be in objectives
storage: null  # Optuna storage mirroring every journal row (sqlite:///<file>, or a journal file path)
study_name: null  # the study in task.storage (null: the run directory's name)
gate: none  # the operator confirms rollouts with Enter (q stops): each, failures (the one after a failed rollout), none (never asks: simulation, the emulator)
max_fall_probability: 0.5  # backend=hardware: a proposal whose fall probability (the optimiser's fall model) is above this is not run but written to rejected.csv (null: no envelope; ignored in simulation)
