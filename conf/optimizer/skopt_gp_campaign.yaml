# The default campaign's optimiser: optimizer=skopt_gp (the lean gp_minimize with gp_hedge) with
# its GP told what the campaign's cost means. Told at the penalty of 100, the falls make the
# GP's mean undershoot to negative costs far from the data, where gp_hedge's PI then proposes;
# told at the worst walking cost, on log(1 + cost), the model describes the walking gaits
# (docs/campaign.md, docs/results.md). Both need a cost that is never negative and a failure
# penalty; optimizer=skopt_gp keeps gp_minimize's choices for any other objective.
defaults:
  - skopt_gp
  - _self_

failures: worst  # a failed rollout is told at the highest cost of the rollouts that walked
cost_transform: log1p  # the GP models log(1 + cost)
