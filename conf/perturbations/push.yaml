# A horizontal push on the body (the force goes through the backend: MuJoCo xfrc_applied,
# PyBullet a force on the rail); `count` > 1 makes a train at seeded random times.
push:
  enabled: true  # use this perturbation (false: its options are kept, it stays off)
  force: 10.0  # N, horizontal force on the body (+x forward, negative: backward)
  start_s: 12.0  # s, start of the push (a train: start of its window)
  duration_s: 0.2  # s, how long each push lasts
  count: 1  # pushes: 1 at start_s; more: a train at seeded random times until end_s
  end_s: 18.0  # s, end of a train's window (count > 1; one push per equal slot)
