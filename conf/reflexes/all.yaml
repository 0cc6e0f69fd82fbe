# Every reflex of supplement S3; late toe-off measures only (its phase deceleration is off).
ltd:
  enabled: true
etd:
  enabled: true
eto:
  enabled: true
lto:
  enabled: true
