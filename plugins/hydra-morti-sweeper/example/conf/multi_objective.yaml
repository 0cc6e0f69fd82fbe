# hydra-optuna-sweeper's multi-objective example with hydra/sweeper=morti.
defaults:
  - override hydra/sweeper: morti  # hydra-morti-sweeper drives the multirun
  - _self_

x: 1  # first coordinate
y: 1  # second coordinate

hydra:
  sweeper:
    optimizer: nsga2  # several directions: nsga2, tpe (multi-objective TPE) or random
    seed: 123  # seeds the sampler
    direction: [minimize, minimize]  # one per value the app returns
    study_name: multi-objective  # the study's name in the storage
    storage: null  # e.g. sqlite:///mo.db: every trial recorded there, the sweep resumable
    n_trials: 20  # trials in all
    n_jobs: 1  # jobs launched together
    params:
      x: range(0, 5, step=0.5)  # one of 0, 0.5, ..., 4.5
      y: range(0, 3, step=0.5)  # one of 0, 0.5, ..., 2.5
