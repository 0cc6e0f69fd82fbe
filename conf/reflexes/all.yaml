# Every reflex of supplement S3; late toe-off measures only (its phase deceleration is off).
defaults:
  - ltd
  - etd
  - eto
  - lto
