# @package _global_
# The paper's simulated campaign (III-E): skopt GP, 15 random then 135 gp_hedge rollouts of a
# trot with every reflex, repeated over three seeds. Run: `morti-lab -m experiment=paper_campaign`.
defaults:
  - override /task: campaign  # Bayesian optimisation over rollouts
  - override /optimizer: skopt_gp  # gp_minimize's GP with gp_hedge (III-E)
  - override /gait: trot  # the paper's gait
  - override /reflexes: all  # every reflex of S3
  - override /backend: mujoco  # the simulator

task:
  rollouts: 150  # rollouts per campaign (III-E)
  initial_random: 15  # random rollouts before the GP models the cost (III-E)

hydra:
  sweep:
    dir: multirun/paper_campaign/${now:%Y-%m-%d_%H-%M-%S}  # one folder per launch
  sweeper:
    params:
      seed: 0,1,2  # independent campaigns; `morti-lab task=compare` draws them as a band
