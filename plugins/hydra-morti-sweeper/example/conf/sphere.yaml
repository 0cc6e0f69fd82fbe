# hydra-optuna-sweeper's sphere example (its example/conf/config.yaml) with hydra/sweeper=morti.
defaults:
  - override hydra/sweeper: morti  # hydra-morti-sweeper drives the multirun
  - _self_

x: 1  # first coordinate; the minimum is at x = 0
y: 1  # second coordinate; the minimum is at y = 0
z: 1  # not used by the app (hydra-optuna-sweeper's test removes it with ~z)
error: false  # true: every job raises (to try max_failure_rate)

hydra:
  sweeper:
    optimizer: tpe  # a morti-lab optimiser: skopt_gp, tpe, cmaes, gp, random, ... or nsga2
    seed: 123  # seeds the optimiser
    direction: minimize  # or maximize, or a list of them for several return values
    study_name: sphere  # the study's name in the storage
    storage: null  # e.g. sqlite:///sphere.db: every trial recorded there, the sweep resumable
    n_trials: 20  # trials in all
    n_jobs: 1  # jobs launched together
    params:
      x: range(-5.5, 5.5, step=0.5)  # one of -5.5, -5.0, ..., 5.0
      y: choice(-5, 0, 5)  # one of the listed values
