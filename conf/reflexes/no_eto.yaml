# Every reflex but early toe-off (eto): the ablation of one reflex.
defaults:
  - all
  - _self_

eto:
  enabled: false  # early toe-off off
