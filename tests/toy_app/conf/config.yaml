# The toy app's value and morti-lab's sweep summary callback.
x: 0.0  # the value's argument; (x - 2)^2 is lowest at x = 2
label: a  # a second key to override in sweeps

hydra:
  job:
    chdir: false  # jobs write through HydraConfig's output_dir
  callbacks:
    sweep_summary:  # summary.csv at the sweep root
      _target_: morti_lab.hydra_callbacks.SweepSummary
