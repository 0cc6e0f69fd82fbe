# What explains the gap between the ideal model and the composed robot's rig (docs/sim2real.md,
# "What explains the gap"): each non-ideality on in robot.rig alone and all but it, beside the
# ideal model and the twin; gap.csv and a printed table. Run: `morti-lab experiment=paper_gap`.
name: gap
seeds: [0, 1, 2]  # each variant's terms are the mean over these seeds (the contact loss is random)
params_file: null  # a best_params.yaml whose keys override params.* (null: params.* alone)
