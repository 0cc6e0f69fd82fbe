# optimizer=nsga2 told which trials fell: constraints [fall] marks a trial at or above failure_cost
# infeasible (Optuna's constraints), the same footing as optimizer=skopt_gp_safe (docs/campaign.md).
defaults:
  - nsga2
  - _self_

constraints: [fall]  # a trial told at or above failure_cost (a fall) is infeasible
