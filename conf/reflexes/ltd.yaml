# Late touchdown (S3 A): a leg past its desired touchdown without contact waits (S16-S17).
ltd:
  enabled: true  # use this reflex
  decay: 0.95  # δ_decay: φ̇ is scaled by decay^b after b control ticks without contact
  margin: 0.0  # rad of warped phase past the desired touchdown before the leg waits
