# Speed of one rollout: rollout loop vs bare physics vs controller; writes bench.json.
name: bench
entrainment_s: 10.0  # s, entrainment part of the timed rollout
evaluation_s: 10.0  # s, evaluated part of the timed rollout
repeats: 3  # timed repetitions of each measurement; the fastest is reported
