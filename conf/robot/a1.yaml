# Unitree A1 from pybullet_data's a1/a1.urdf (docs/robots.md): 12 kg, 0.2 m thigh and calf.
defaults:
  - urdf
  - _self_
name: a1
file: pybullet_data:a1/a1.urdf
legs: auto  # FL_hip/upper/lower_joint (hip: abduction), RL/RR the hind legs, the toe links the feet
stand:
  knee_flexion_deg: 90.0  # deg: the body frame 0.30 m above the floor
motors:
  hip_max_torque: 33.5  # N m, A1's peak joint torque (the file's 55 N m is the gearbox's bound)
  knee_max_torque: 33.5  # N m
  armature: 0.01  # kg m^2, the rotor reflected through the 1:9.1 gear
  damping: 0.1  # N m s/rad
contact:
  threshold_n: 10.0  # N, about a tenth of a foot's share of the weight
  friction: 0.8
reference:
  fall_height_m: 0.15  # m, half the 0.30 m standing height
params:  # a trot that walks at the standing pose (docs/robots.md)
  hip_offset: 0.0
  hip_amplitude: 12.0
  knee_amplitude: 30.0
  knee_offset: 5.0
  frequency: 2.0
  knee_phase_shift: 0.1
  duty_factor_front: 0.55
  duty_factor_hind: 0.55
  overswing: 0.1
control:
  hip_pid: {kp: 80.0, ki: 0.0, kd: 2.0, integral_limit: 0.2}
  knee_pid: {kp: 80.0, ki: 0.0, kd: 2.0, integral_limit: 0.2}
  knee_flex_only: false
  start_frequency: null  # Hz at reset (control.initial.frequency); null: the target, as a free robot in a diagonal stance tips over while the frequency ramps up from 0
