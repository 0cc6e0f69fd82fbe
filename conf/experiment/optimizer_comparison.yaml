# @package _global_
# Optimiser comparison: 60-rollout campaigns of skopt GP, Optuna TPE, CMA-ES and random search,
# three seeds each. Run: `morti-lab -m experiment=optimizer_comparison`, then
# `morti-lab task=compare task.sweep=<sweep dir>` for best cost, rollouts to converge, wall time.
defaults:
  - override /task: campaign  # one campaign per job; the optimizer group is swept

task:
  rollouts: 60  # rollouts per campaign
  initial_random: 10  # random rollouts before a model-based optimiser takes over

hydra:
  sweep:
    dir: multirun/optimizer_comparison/${now:%Y-%m-%d_%H-%M-%S}  # one folder per launch
  sweeper:
    params:
      optimizer: skopt_gp,tpe,cmaes,random  # the optimisers compared
      seed: 0,1,2  # independent campaigns per optimiser
