# Compare the jobs of a finished multirun: its table, and best cost against rollouts for campaigns.
name: compare
sweep: ???  # the multirun's sweep directory (the folder with summary.csv and the job folders)
tolerance: 0.05  # a campaign has converged once its best is within this share of its final best
band: minmax  # seeds' spread around the median line: minmax or quartiles (25-75 %)
repeat_keys: [seed]  # overrides that repeat a choice rather than define it (drawn as its band)
push_trace: true  # ablation sweeps: re-run one push with and without reflexes and draw its trace
reference_point: null  # multi-objective sweeps: hypervolume reference, one value per objective in its units (null: 10% of the range beyond the worst)
target_cost: 3.0  # campaigns: rollouts until a cost at or below this (the campaign goal for the best cost)
block: 30  # campaigns: the feedback median of the first and of the last this many rollouts, and the falls in the first
