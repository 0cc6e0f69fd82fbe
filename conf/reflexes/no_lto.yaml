# Every reflex but late toe-off (lto): the ablation of one reflex.
defaults:
  - all
  - _self_

lto:
  enabled: false  # late toe-off off
