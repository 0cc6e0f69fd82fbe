# Every rollout of every task (rollout, campaign, calibrate, parity, bench, ...): the paper's protocol.
entrainment_s: 10.0  # s, entrainment from standing still, not evaluated
evaluation_s: 10.0  # s, the evaluated window after entrainment
stop_at_fall: true  # end the simulation at a fall (the cost evaluates up to it)
