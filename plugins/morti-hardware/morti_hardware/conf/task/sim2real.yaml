# A campaign's optimum (or a validation's mean) beside a validation's sets: sim2real.md and a
# Fig. 5-style figure. Checked by morti_hardware.task_options.Sim2RealOptions.
name: sim2real
sim: ???  # a campaign's run directory (rollouts.csv: its optimum) or a validation's (validation.csv: its sets' mean, e.g. the emulated ideal model's)
real: ???  # a validation's run directory (validation.csv): the hardware sets
