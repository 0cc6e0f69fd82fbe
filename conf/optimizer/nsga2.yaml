# Optuna's NSGA-II: a multi-objective genetic algorithm for task.objectives (docs/campaign.md).
name: nsga2
population_size: null  # trials per generation (null: task.initial_random, so generation 0 is the random rollouts)
mutation_prob: null  # per-parameter mutation probability (null: 1 / number of parameters)
crossover_prob: 0.9  # probability that a child is a crossover of two parents
swapping_prob: 0.5  # uniform crossover: probability of taking each parameter from the other parent
constraints: []  # [fall]: Optuna's constraints_func marks a trial told at or above failure_cost (a fall) infeasible
failure_cost: 100.0  # a told cost at or above this is a fall (cost.failure_penalty)
