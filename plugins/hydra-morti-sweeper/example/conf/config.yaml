# The example app's values and the morti sweeper's search space.
defaults:
  - override hydra/sweeper: morti  # hydra-morti-sweeper drives the multirun
  - _self_

x: 0.0  # first coordinate; the minimum is at x = 2
y: 0.0  # second coordinate; the minimum is at y = -1
shift: false  # adds 1 to the value when true

hydra:
  sweeper:
    optimizer: tpe  # a morti-lab optimiser: skopt_gp, tpe, cmaes, gp, random, ...
    n_trials: 30  # jobs in all
    n_jobs: 3  # jobs per ask, launched together
    params:
      x: interval(-5, 5)  # real interval
      y: int(interval(-3, 3))  # integers -3 ... 3
      shift: choice(false, true)  # a categorical choice
