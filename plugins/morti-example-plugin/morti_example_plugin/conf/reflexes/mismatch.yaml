# The reflex mismatch (measures a contact the warped phase does not expect; acts on nothing),
# switched on with +reflexes.mismatch.enabled=true.
mismatch:
  margin: 0.2  # rad around touchdown (0, 2π) and toe-off (π) where a mismatch is ignored
