# Optuna's Gaussian-process sampler; needs torch: pip install 'morti-lab[gp]' (a CPU wheel is enough).
name: gp
deterministic_objective: false  # true: no noise term in the GP (repeatable rollouts)
