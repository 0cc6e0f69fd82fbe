# Speed of one rollout: rollout loop vs bare physics vs controller; writes bench.json.
name: bench
repeats: 3  # timed repetitions of each measurement; the fastest is reported
