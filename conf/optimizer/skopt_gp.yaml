# scikit-optimize's GP with gp_hedge, built as gp_minimize does (the paper's optimiser, III-E),
# with the acquisition search and hyperparameter fits cut to keep its overhead small.
name: skopt_gp
acq_func: gp_hedge  # probabilistic choice of LCB, EI and PI (gp_minimize: gp_hedge)
acq_optimizer: sampling  # best of n_points random candidates (gp_minimize: auto = lbfgs)
n_points: 2000  # random candidates the acquisition is evaluated at (gp_minimize: 10000)
n_restarts_optimizer: 5  # lbfgs runs per acquisition, unused with sampling (gp_minimize: 5)
xi: 0.01  # EI/PI improvement margin (gp_minimize: 0.01)
kappa: 1.96  # LCB exploration weight (gp_minimize: 1.96)
noise: gaussian  # GP noise level learnt with the kernel (gp_minimize: gaussian)
gp_restarts: 0  # extra random starts of the GP hyperparameter fit (gp_minimize: 2)
hyperparameter_refit_every: 1  # refit kernel hyperparameters every k-th update (gp_minimize: 1)
