# The paper's hardware validation around an optimum (III-F): validation.csv, resumable. The settling
# on the belt before a window may start and the window are rollout.entrainment_s and
# rollout.evaluation_s. Checked by morti_hardware.task_options.ValidationOptions.
name: hardware_validation
params_file: null  # a campaign's best_params.yaml: the optimum (null: params.*)
sets: 10  # parameter sets around the optimum
variation: 0.1  # each varied parameter within ± this share of its optimum
air_s: 5.0  # s, entrainment in the air before the robot is lowered
lowering_wait_s: 120.0  # s, how long the loop waits for the robot to be lowered
run_s: 60.0  # s, on the treadmill after lowering
stable_tolerance: 0.2  # stable: speeds of the two cycles before differ by less than this share
write_trace: true  # write trace.csv into each set's directory
resume: null  # a validation directory to continue (null: a new validation)
