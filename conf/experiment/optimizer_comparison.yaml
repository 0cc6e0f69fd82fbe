# @package _global_
# Optimiser comparison: 60-rollout campaigns of the skopt GPs (the default told a fall at the worst
# walking cost, the one that models falls apart), Optuna TPE and NSGA-II with and without the
# fall constraint, CMA-ES and random search, three seeds each. Run:
# `morti-lab -m experiment=optimizer_comparison`, then `morti-lab task=compare task.sweep=<sweep dir>`
# for best cost, falls, the feedback's change, rollouts to a cost of 3.0 and wall time per optimiser.
# The campaign goals of docs/results.md: add task.rollouts=150 task.initial_random=15 seed=range(10).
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
      optimizer: skopt_gp,skopt_gp_campaign,skopt_gp_safe,tpe,tpe_constrained,nsga2,nsga2_constrained,cmaes,random  # the optimisers compared (gp, gp_constrained: with torch installed)
      seed: 0,1,2  # independent campaigns per optimiser
