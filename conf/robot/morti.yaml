# Morti (Table S1) with the modelling choices the paper leaves open (docs/robot.md).
name: morti
body:
  length: 0.35  # m, shoulder-hip distance (Table S1)
  width: 0.12  # m, shoulder-shoulder distance (Table S1)
  thickness: 0.03  # m, height of the body's collision box
  mass: 2.68  # kg, body with motors, electronics and rail carriage: 3.6 kg less the legs (Table S1)
  pitch_inertia: 0.03  # kg m^2, body inertia about the pitch axis through its COM (calibrated)
  hip_height: 0.0  # m, hip axes above the body's COM
leg:
  femur_length: 0.13  # m, hip to knee (the three segments sum to 408 mm, Table S1)
  shank_length: 0.15  # m, knee to ankle
  foot_length: 0.128  # m, ankle to the FootTile dome's centre
  femur_mass: 0.08  # kg, femur with knee pulley and cam (calibrated)
  shank_mass: 0.10  # kg, shank with the parallel mechanism's rod
  foot_mass: 0.05  # kg, foot segment with the FootTile sensor
  femur_angle: 12.91  # deg, femur forward of vertical at zero angles, toe then below the hip (calibrated)
  knee_max: 100.0  # deg, knee flexion limit; the extension hard stop is at 0
  ankle_max: 100.0  # deg, ankle flexion limit relative to the shank
  ankle_stop: 0.0  # deg, hard stop: least foot flexion relative to the parallel mechanism
springs:
  knee_stiffness: 10.89  # N/mm, monoarticular knee spring (Table S1)
  knee_cam_radius: 0.030  # m, knee cam radius (Table S1): k·r² = 9.8 N m/rad
  biarticular_stiffness: 9.8  # N/mm, biarticular spring (Table S1)
  biarticular_lever: 0.025  # m, its moment arm at knee and ankle: k·r² = 6.1 N m/rad
  knee_preload: 0.0  # deg, knee spring rest angle below the extension stop (0: relaxed there)
motors:
  torque_constant: 0.083  # N m/A, MN7005 KV115 outrunner (60 / (2π·115))
  hip_gear: 5.0  # hip planetary gearbox 1:5 (Table S1)
  knee_gear: 12.0  # knee cable drive 1:12, flexes only (Table S1)
  hip_max_torque: 6.2  # N m at the hip (Table S1); sets the hip current limit
  knee_max_torque: 14.9  # N m at the knee (Table S1); sets the knee current limit
  hip_armature: 0.001  # kg m^2, rotor inertia reflected through the hip gear
  knee_armature: 0.002  # kg m^2, rotor and cable inertia reflected to the knee
  joint_damping: 0.02  # N m s/rad, viscous friction of every leg joint
foot:
  dome_radius: 0.005  # m, FootTile dome radius (10 mm diameter, Table S1)
  friction: 1.0  # sliding friction coefficient of the dome on the treadmill belt (calibrated)
  idle_pressure: 98.7  # kPa, FootTile reading without contact (98.5-99 kPa, S1)
  pressure_gain: 2.0  # kPa/N, FootTile pressure rise per newton of normal force
  contact_threshold: 100.0  # kPa, contact above this pressure (S1)
  pressure_time_constant: 0.00971  # s, first-order lag of the dome pressure behind the normal force (calibrated)
  pressure_noise: 0.0  # kPa, std of seeded Gaussian noise on each pressure sample (0: exact)
initial:
  hip: 0.0  # deg, hip angle of every leg at reset
  knee: 5.0  # deg, knee flexion of every leg at reset
  drop: 0.002  # m, toes above the ground at reset
  perturbation: 0.0  # deg, std of a seeded random hip-angle perturbation at reset
rig:  # the rig's non-idealities (docs/robot.md, "Non-idealities"): every one 0 (off) by default
  backlash_deg: 0.0  # deg, free play of each hip and knee gearbox at the joint (the rotor crosses it on the motor's armature)
  joint_coulomb_nm: 0.0  # N m, Coulomb (dry) friction of every leg joint
  joint_viscous_nms: 0.0  # N m s/rad, viscous friction of every leg joint beyond the motors' damping
  rail_friction_n: 0.0  # N, Coulomb friction of the carriage along the rail (rail mount only)
  carriage_mass_kg: 0.0  # kg, a carriage that slides in x and z with the body but does not pitch (Morti's boom only)
  foot_stiffness_n_per_m: 0.0  # N/m, normal stiffness of each foot's contact (a soft dome); 0: the backend's contact
  foot_damping_ns_per_m: 0.0  # N s/m, normal damping of each foot's contact (with foot_stiffness_n_per_m)
  contact_loss_rate_hz: 0.0  # 1/s per foot: how often a foot in contact starts reading no contact
  contact_loss_s: 0.0  # s, how long each contact loss lasts (whole contact samples, at least one)
  actuation_latency_ticks: 0  # control ticks (2 ms at 500 Hz) between a command and its arrival at the drivers
  current_bandwidth_hz: 0.0  # Hz, -3 dB bandwidth of the motor drivers' current loop (first order); 0: ideal
  sensor_latency_ticks: 0  # control ticks between a joint or contact reading and the controller seeing it
randomize:  # draw robot.rig per rollout around its values (docs/sim2real.md, "A campaign over the rig's draws")
  spread: 0.0  # each rig key that is on drawn uniformly within ±spread of its value (0.2: ±20 %); 0: off
  draws: 1  # draws per rollout (seeds (seed, draw): the same draws for every proposal); its cost is their mean (a campaign: 2, docs/sim2real.md "Robust matching")
mount: rail  # Morti runs on its boom: the body held to the sagittal plane (x, z, pitch)
mounts: [rail]  # its legs lie in one plane: no free mount
reference:  # sizes the failure rules use (cost.failure.min_height_m)
  fall_height_m: 0.15  # m, a fall: body height z below this (~40% of the 0.37 m standing height)
params:  # the default CPG parameters (params.* take these unless set): the paper's simulation optimum (Table S6)
  hip_offset: 0.0  # Θ_hipOffset, deg
  hip_amplitude: 16.0  # Θ_hipAmplitude, deg
  knee_amplitude: 30.0  # Θ_kneeAmplitude, deg
  knee_offset: 5.0  # Θ_kneeOffset, deg (knee flexion in stance; see docs/cpg.md)
  frequency: 1.0  # f, Hz
  knee_phase_shift: 0.1  # δ_φ,knee: knee flexion onset after toe-off, share of the swing (S7)
  duty_factor_front: 0.56  # D_front
  duty_factor_hind: 0.56  # D_hind
  overswing: 0.13  # δ_overSwing, rad
space:  # the campaign's search box (task.space takes these unless set): Table S6
  hip_offset: [-5.0, 5.0]  # Θ_hipOffset, deg
  hip_amplitude: [5.0, 20.0]  # Θ_hipAmplitude, deg
  duty_factor_front: [0.3, 0.6]  # D_front
  duty_factor_hind: [0.3, 0.6]  # D_hind
  knee_phase_shift: [-0.6283185307179586, 0.6283185307179586]  # δ_φ,knee, rad: ±0.2π
  overswing: [-0.6283185307179586, 0.6283185307179586]  # δ_overSwing, rad: ±0.2π
control:  # the joint loops (control.* take these unless set), gains at the joint
  hip_pid:  # hip position loop (S14)
    kp: 15.0  # N m/rad (docs/robot.md, model log 7: measured against 10, 20 and 30)
    ki: 0.0  # N m/(rad s)
    kd: 0.8  # N m s/rad: about critical damping of the swinging leg
    integral_limit: 0.2  # rad·s: anti-windup bound of the error integral
  knee_pid:  # knee position loop (S15)
    kp: 15.0  # N m/rad
    ki: 0.0  # N m/(rad s)
    kd: 0.4  # N m s/rad (docs/robot.md, model log 8: measured against 0.2 and 0.55)
    integral_limit: 0.2  # rad·s: anti-windup bound of the error integral
  knee_flex_only: true  # the cable drive can only flex the knee
  start_frequency: 0.0  # Hz, the CPG's frequency at reset (control.initial.frequency): from standing still
