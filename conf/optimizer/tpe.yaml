# Optuna's tree-structured Parzen estimator (multi-objective too: task.objectives).
name: tpe
n_ei_candidates: 24  # candidates scored by expected improvement per proposal
multivariate: true  # model the parameters jointly instead of one by one
constant_liar: true  # treat running trials as bad so parallel workers spread out
constraints: []  # [fall]: Optuna's constraints_func marks a trial told at or above failure_cost (a fall) infeasible
failure_cost: 100.0  # a told cost at or above this is a fall (cost.failure_penalty)
