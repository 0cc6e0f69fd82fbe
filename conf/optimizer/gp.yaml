# Optuna's Gaussian-process sampler; needs torch: pip install 'morti-lab[gp]' (a CPU wheel is enough).
name: gp
deterministic_objective: false  # true: no noise term in the GP (repeatable rollouts)
constraints: []  # [fall]: Optuna's constraints_func marks a trial told at or above failure_cost (a fall) infeasible
failure_cost: 100.0  # a told cost at or above this is a fall (cost.failure_penalty)
