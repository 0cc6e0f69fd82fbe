# scikit-optimize's GP exactly with gp_minimize's defaults (the paper's optimiser, III-E).
name: skopt_gp
acq_func: gp_hedge  # probabilistic choice of LCB, EI and PI
acq_optimizer: auto  # lbfgs from the best sampled candidates
n_points: 10000  # random candidates the acquisition is evaluated at
n_restarts_optimizer: 5  # lbfgs runs per acquisition
xi: 0.01  # EI/PI improvement margin
kappa: 1.96  # LCB exploration weight
hedge_eta: 1.0  # gp_hedge: the softmax weight of the acquisitions' gains
noise: gaussian  # GP noise level learnt with the kernel
gp_restarts: 2  # extra random starts of the GP hyperparameter fit
hyperparameter_refit_every: 1  # refit the kernel hyperparameters at every model update
cost_transform: none  # the GP models the cost itself
fast_prediction: false  # skopt's own GP prediction code
failures: penalty  # the GP is told the failure penalty
failure_cost: 100.0  # a told cost at or above this counts as a failure (cost.failure_penalty)
