# The same rollout on several backends, side by side (cost terms, distance, reflexes, torque).
name: parity
backends: [mujoco, pybullet]  # backends compared, in column order (the run's backend.* applies to its own)
entrainment_s: 10.0  # s, entrainment from standing still, not evaluated
evaluation_s: 10.0  # s, the evaluated window after entrainment
params_file: null  # a best_params.yaml whose keys override params.* (null: params.* alone)
stop_at_fall: true  # end each simulation at a fall (the cost evaluates up to it)
write_trace: true  # write each backend's trace.csv beside its result.json
