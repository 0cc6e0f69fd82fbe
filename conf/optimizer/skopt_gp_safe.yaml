# The two outcomes of a rollout modelled apart (EI with constraints, Gelbart et al. 2014): a GP of
# the cost of the rollouts that walked, a GP classifier of falling fitted to every rollout, and
# an acquisition weighted by the probability of walking and restricted to gaits whose predicted
# probability of falling is at most max_fall_probability (docs/campaign.md). The journal, the
# cost and the failure penalty are the paper's; only what the models are told differs.
name: skopt_gp_safe
acq_func: EI  # acquisition on the walking cost: EI, PI or LCB (LCB: restricted, never weighted)
weight_by_walk: true  # EI and PI multiplied by the predicted probability of walking
max_fall_probability: 0.05  # candidates predicted to fall more likely than this are not proposed (1: no restriction)
n_points: 3000  # random candidates the acquisition is evaluated at
local_points: 1000  # once a fall is told, more candidates, each beside a walking rollout drawn at random
local_scale: 0.05  # their standard deviation from it per parameter, in the unit cube
n_restarts_optimizer: 1  # L-BFGS runs from the best candidates (0: the best candidate as it is)
xi: 0.01  # EI/PI improvement margin, in modelled cost units
kappa: 1.96  # LCB exploration weight
noise: gaussian  # noise level of both GPs, learnt with the kernel (or a fixed variance)
fall_length_scale_max: 0.3  # the classifier's longest length scale in the unit cube: beyond about this from every rollout the prior (the random rollouts' fall rate) holds
fall_kernel: isotropic  # the classifier's Matern 5/2: one length scale (isotropic; better calibrated here, docs/campaign.md) or one per parameter (anisotropic)
hyperparameter_refit_every: 5  # fit both kernels' hyperparameters every 5 rollouts told after task.initial_random (each time before)
cost_transform: log1p  # the cost GP models log(1 + cost) (log1p) or the cost (none)
failure_cost: 100.0  # a told cost at or above this is a fall (cost.failure_penalty); rejected proposals are told there too
