# @package _global_
# Reflex ablation under perturbation: rollouts at the CPG parameters of `params` (Table S6
# optimum) with every reflex, none, and each one left out, on flat ground and under a push, a
# ground step, a low-friction patch and FootTile dropout, over ten seeds (6 x 5 x 10 = 300
# rollouts in 30 jobs: each job rolls out its ten seeds with one backend, task.seeds).
# The seeds draw the initial hip perturbation and the FootTile pressure noise switched on here
# (and the dropout's faults), so each seed is another rollout.
# Run: `morti-lab -m experiment=reflex_ablation hydra/launcher=joblib`, then
# `morti-lab task=compare task.sweep=<the sweep directory>` (docs/sweeps.md).
defaults:
  - override /task: rollout  # one rollout per job, at params.*
  - override /gait: trot  # the paper's gait

robot:
  initial:
    perturbation: 2.0  # deg, std of the seeded hip-angle perturbation at reset
  foot:
    pressure_noise: 0.2  # kPa, std of the seeded FootTile pressure noise per sample

task:
  write_trace: false  # result.json only; task=compare re-runs the push it draws, with its trace
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]  # each job rolls out ten seeds (seed_<s>/): 30 jobs, not 300

hydra:
  sweep:
    dir: multirun/reflex_ablation/${now:%Y-%m-%d_%H-%M-%S}  # one folder per launch
  sweeper:
    params:
      reflexes: all,none,no_ltd,no_etd,no_eto,no_lto  # which reflexes are enabled
      perturbations: none,push,step,friction,sensor_dropout  # what disturbs the rollout
