# One rollout (the paper's protocol): entrainment from standing still, then the evaluated window.
name: rollout
params_file: null  # a best_params.yaml whose keys override params.* (null: params.* alone)
write_trace: true  # write trace.csv beside result.json
render: false  # write rollout.mp4 (MuJoCo's offscreen renderer, headless: EGL or OSMesa)
render_fps: 30  # frames per simulated second of rollout.mp4
viewer: false  # show the rollout in MuJoCo's interactive viewer (needs a desktop)
seeds: null  # a list of seeds to roll out one after another in this job, each into seed_<s>/ (null: the run's seed)
