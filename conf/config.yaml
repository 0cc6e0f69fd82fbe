# morti-lab: the paper's neuroplastic-matching campaign on MuJoCo (Ruppert & Badri-Spröwitz).
# Every group below is one swappable part; `morti-lab --help` lists the choices.
defaults:
  - task: campaign  # what a run does: campaign, rollout, cpg, bench, plugins, ...
  - robot: morti  # the robot model (Table S1 plus documented modelling choices)
  - backend: mujoco  # where rollouts run: mujoco, pybullet, ...
  - gait: trot  # phase offsets of the CPG network (Table S4)
  - reflexes: all  # the contact reflexes that are enabled (supplement S3)
  - control: default  # CPG network constants, smoothing rates, joint PID gains
  - rollout: default  # every rollout's entrainment and evaluated window, and whether a fall ends it
  - cost: paper  # weighted cost terms (Table S3) and the failure penalty
  - optimizer: skopt_gp_campaign  # how the campaign proposes parameters (skopt_gp, told what a fall is)
  - executor: process  # how rollouts are run: serial, process, ray
  - calibration: morti  # robot keys task=calibrate may fit, with ranges and reasons
  - perturbations: []  # disturbances of a rollout, a list: [push, step, rough, friction, sensor_dropout]
  - _self_
  - experiment: null  # a preset of conf/experiment/ (`-m experiment=reflex_ablation`)
  - override hydra/help: morti  # `morti-lab --help`: groups, choices and examples
  - override hydra/job_logging: morti  # the console: warnings only, INFO in the log files

seed: 0  # seeds the optimiser, the rollouts' initial conditions and everything random

# CPG parameters p_m (Table S2); defaults: the robot's (robot.params; Morti's are the paper's
# simulation optimum, Table S6).
params:
  hip_offset: ${robot.params.hip_offset}  # Θ_hipOffset, deg
  hip_amplitude: ${robot.params.hip_amplitude}  # Θ_hipAmplitude, deg
  knee_amplitude: ${robot.params.knee_amplitude}  # Θ_kneeAmplitude, deg
  knee_offset: ${robot.params.knee_offset}  # Θ_kneeOffset, deg (knee flexion in stance; see docs/cpg.md)
  frequency: ${robot.params.frequency}  # f, Hz
  knee_phase_shift: ${robot.params.knee_phase_shift}  # δ_φ,knee: knee flexion onset after toe-off, share of the swing (S7)
  duty_factor_front: ${robot.params.duty_factor_front}  # D_front
  duty_factor_hind: ${robot.params.duty_factor_hind}  # D_hind
  overswing: ${robot.params.overswing}  # δ_overSwing, rad
  # per leg pair, +params.<name>_front=<value> (or _hind) overrides a value above (docs/cpg.md)

hydra:
  job:
    chdir: false
  callbacks:
    sweep_summary:  # a multirun leaves summary.csv (one row per job) at its sweep root
      _target_: morti_lab.hydra_callbacks.SweepSummary
      filename: summary.csv  # name of the summary file at the sweep root
