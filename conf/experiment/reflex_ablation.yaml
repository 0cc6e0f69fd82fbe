# @package _global_
# Reflex ablation: rollouts at the CPG parameters of `params` (Table S6 optimum) with every
# reflex, none, and each one left out, over three seeds of the initial conditions.
# Run: `morti-lab -m experiment=reflex_ablation`; summary.csv compares cost, distance and activity.
defaults:
  - override /task: rollout  # one rollout per job, at params.*
  - override /gait: trot  # the paper's gait

hydra:
  sweep:
    dir: multirun/reflex_ablation/${now:%Y-%m-%d_%H-%M-%S}  # one folder per launch
  sweeper:
    params:
      reflexes: all,none,no_ltd,no_etd,no_eto,no_lto  # which reflexes are enabled
      seed: 0,1,2  # initial conditions of each rollout
