# Every reflex but early touchdown (etd): the ablation of one reflex.
defaults:
  - all
  - _self_

etd:
  enabled: false  # early touchdown off
