# hydra-optuna-sweeper's custom-search-space example with hydra/sweeper=morti.
defaults:
  - override hydra/sweeper: morti  # hydra-morti-sweeper drives the multirun
  - _self_

x: 1  # swept by the optimiser
y: 1  # swept by the optimiser
z: 100  # set by configure, near x
max_z_difference_from_x: 0.5  # how far from x configure lets z go

hydra:
  sweeper:
    optimizer: tpe  # a morti-lab optimiser: skopt_gp, tpe, cmaes, gp, random, ... or nsga2
    seed: 123  # seeds the optimiser
    direction: minimize  # or maximize
    study_name: custom-search-space  # the study's name in the storage
    storage: null  # e.g. sqlite:///custom.db: every trial recorded there, the sweep resumable
    n_trials: 20  # trials in all
    n_jobs: 1  # jobs launched together
    params:
      x: range(-5.5, 5.5, 0.5)  # one of -5.5, -5.0, ..., 5.0
      y: choice(-5, 0, 5)  # one of the listed values
    # f(cfg, trial) that adds z and w to each trial (example/ is on sys.path when the app runs)
    custom_search_space: custom_search_space.configure
