# Every reflex but late touchdown (ltd): the ablation of one reflex.
defaults:
  - all
  - _self_

ltd:
  enabled: false  # late touchdown off
