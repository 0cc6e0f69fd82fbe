# The same rollout on several backends, side by side (cost terms, distance, reflexes, torque).
name: parity
backends: [mujoco, pybullet]  # backends compared, in column order (the run's backend.* applies to its own)
params_file: null  # a best_params.yaml whose keys override params.* (null: params.* alone)
write_trace: true  # write each backend's trace.csv beside its result.json
