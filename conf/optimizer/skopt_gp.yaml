# scikit-optimize's GP with gp_hedge, built as gp_minimize does (the paper's optimiser, III-E),
# with a lighter acquisition search, fewer kernel fits and a vectorised prediction (optimizer=skopt_gp_faithful has
# gp_minimize's values; docs/campaign.md gives the measured overhead and best costs of both).
name: skopt_gp
acq_func: gp_hedge  # probabilistic choice of LCB, EI and PI (gp_minimize: gp_hedge)
acq_optimizer: lbfgs  # L-BFGS from the best sampled candidates (gp_minimize: auto = lbfgs)
n_points: 3000  # random candidates the acquisition is evaluated at (gp_minimize: 10000)
n_restarts_optimizer: 1  # L-BFGS runs per acquisition function (gp_minimize: 5)
xi: 0.01  # EI/PI improvement margin (gp_minimize: 0.01)
kappa: 1.96  # LCB exploration weight (gp_minimize: 1.96)
hedge_eta: 1.0  # gp_hedge: the softmax weight of the acquisitions' gains, in cost units (gp_minimize: 1.0)
noise: gaussian  # GP noise level learnt with the kernel (gp_minimize: gaussian)
gp_restarts: 0  # extra random starts of the GP hyperparameter fit (gp_minimize: 2)
hyperparameter_refit_every: 5  # fit kernel hyperparameters at each of the first task.initial_random model updates, then every 5th (gp_minimize: every one)
fast_prediction: true  # vectorised GP prediction for the Matern 5/2 kernel, the same values (gp_minimize: skopt's code)
cost_transform: none  # the GP models the cost (none, as gp_minimize) or log(1 + cost) (log1p; docs/campaign.md)
failures: penalty  # what the GP is told for a failed rollout: the penalty (as gp_minimize) or worst (the highest cost of a rollout that walked)
failure_cost: 100.0  # a told cost at or above this counts as a failure (cost.failure_penalty)
