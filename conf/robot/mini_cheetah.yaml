# MIT Mini Cheetah from pybullet_data's mini_cheetah/mini_cheetah.urdf (docs/robots.md): 9 kg.
# The file's thigh inertias break MuJoCo's triangle inequality: repair balanceinertia.
defaults:
  - urdf
  - _self_
name: mini_cheetah
file: pybullet_data:mini_cheetah/mini_cheetah.urdf
repair: [balanceinertia]
legs:
  FL: {abduction: torso_to_abduct_fl_j, hip: abduct_fl_to_thigh_fl_j, knee: thigh_fl_to_knee_fl_j, foot: toe_fl}
  FR: {abduction: torso_to_abduct_fr_j, hip: abduct_fr_to_thigh_fr_j, knee: thigh_fr_to_knee_fr_j, foot: toe_fr}
  HL: {abduction: torso_to_abduct_hl_j, hip: abduct_hl_to_thigh_hl_j, knee: thigh_hl_to_knee_hl_j, foot: toe_hl}
  HR: {abduction: torso_to_abduct_hr_j, hip: abduct_hr_to_thigh_hr_j, knee: thigh_hr_to_knee_hr_j, foot: toe_hr}
stand:
  knee_flexion_deg: 90.0
motors:  # the file's joints are continuous, without effort limits
  hip_max_torque: 17.0  # N m, Mini Cheetah's hip (Katz et al. 2019)
  knee_max_torque: 26.0  # N m, its knee through the 1.55 belt
  armature: 0.005  # kg m^2
  damping: 0.05  # N m s/rad
contact:
  threshold_n: 8.0  # N
  friction: 0.8
reference:
  fall_height_m: 0.13  # m, half the standing height
params:
  hip_offset: 0.0
  hip_amplitude: 12.0
  knee_amplitude: 30.0
  knee_offset: 5.0
  frequency: 2.0
  knee_phase_shift: 0.1
  duty_factor_front: 0.55
  duty_factor_hind: 0.55
  overswing: 0.1
space:  # its own search box (docs/robots.md): urdf.yaml's (Morti's Table S6) moved to where its first campaigns' bests lay
  hip_offset: [-16.0, 4.0]  # deg: the bests sat on urdf.yaml's lower face, -8
  hip_amplitude: [5.0, 15.0]  # deg: the bests 8.9-12.5; above 15 its reflexes fire and it falls
  duty_factor_front: [0.4, 0.75]
  duty_factor_hind: [0.4, 0.75]
  knee_phase_shift: [-0.6283185307179586, 0.6283185307179586]
  overswing: [-0.6283185307179586, 0.6283185307179586]
control:
  hip_pid: {kp: 50.0, ki: 0.0, kd: 1.0, integral_limit: 0.2}
  knee_pid: {kp: 50.0, ki: 0.0, kd: 1.0, integral_limit: 0.2}
  knee_flex_only: false
  start_frequency: null  # Hz at reset (control.initial.frequency); null: the target, as a free robot in a diagonal stance tips over while the frequency ramps up from 0
