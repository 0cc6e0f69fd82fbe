# No reflex: the open-loop CPG (options kept so that they can still be overridden).
defaults:
  - all
  - _self_

ltd:
  enabled: false  # late touchdown off
etd:
  enabled: false  # early touchdown off
eto:
  enabled: false  # early toe-off off
lto:
  enabled: false  # late toe-off off
