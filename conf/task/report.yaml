# The paper's figures for a finished run, written into that run directory with a report.md.
name: report
run: ???  # the run directory to report on: a campaign's (rollouts.csv) or a rollout's (trace.csv)
cpg_strides: 2.0  # strides shown in Fig. 4a (the last ones of the trace)
reflex_strides: 3.0  # strides shown in Fig. 4b (the last ones of the trace)
footfall_strides: 10  # strides averaged in the footfall diagram (Fig. S3)
rerun_best: true  # re-run a campaign's best rollout when no trace of it was kept
