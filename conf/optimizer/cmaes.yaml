# Optuna's CMA-ES sampler.
name: cmaes
sigma0: null  # initial step size in the unit box (null: Optuna's choice)
popsize: null  # population size (null: 4 + 3 ln(dimensions))
