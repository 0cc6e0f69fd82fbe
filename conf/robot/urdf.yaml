# A quadruped from a URDF file (docs/robots.md): every key a file robot has, with the values a
# robot's own file (conf/robot/a1.yaml, or yours with `defaults: [urdf]`) changes.
name: urdf
file: ???  # the URDF: a path, or pybullet_data:<path> for a file pybullet_data ships (a1/a1.urdf)
mount: rail  # rail: the body held to the sagittal plane (x, z, pitch), as Morti on its boom; free: a floating base in 3D
mounts: [rail, free]  # the mounts this robot supports
legs: auto  # per leg FL, FR, HL, HR: {abduction, hip, knee, foot}; auto: from Unitree-style joint names
repair: []  # MuJoCo compiler repairs the file needs: balanceinertia, boundmass, boundinertia
collision: feet  # feet: only the feet touch the floor (spheres); file: every collision element of the file
signs:  # +1 or -1: the file's joint direction that swings the foot forward (hip) and flexes the knee
  hip: null  # null: from the hip axis (a +y axis swings the foot back: -1)
  knee: null  # null: from the knee axis, as the hip
stand:  # the nominal standing pose, the CPG's zero: the knee flexed, the foot below the hip
  knee_flexion_deg: 90.0  # deg, knee flexion from the file's straight leg
  abduction_deg: 0.0  # deg, every abduction joint held here (the file's direction)
motors:  # where the file's <limit effort> and <dynamics> do not say
  hip_max_torque: null  # N m at the hip; null: the file's effort limit
  knee_max_torque: null  # N m at the knee; null: the file's effort limit
  abduction_kp: 100.0  # N m/rad, the position loop that holds each abduction joint
  abduction_kd: 2.0  # N m s/rad
  armature: 0.0  # kg m^2, reflected rotor inertia of every leg joint
  damping: 0.1  # N m s/rad, viscous friction of every leg joint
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
contact:  # a contact-force threshold per foot (the plain sensor of A1-class robots)
  threshold_n: 5.0  # N, contact while the foot's normal force is above this
  friction: 0.8  # sliding friction coefficient of the feet on the floor
initial:
  drop: 0.005  # m, feet above the ground at reset
  perturbation: 0.0  # deg, std of a seeded random hip-angle perturbation at reset
reference:  # sizes the failure rules use (cost.failure.min_height_m)
  fall_height_m: null  # m, a fall: the body below this; null: half the standing height
params:  # the robot's default CPG parameters (params.* take these unless set)
  hip_offset: 0.0
  hip_amplitude: 12.0
  knee_amplitude: 30.0
  knee_offset: 5.0
  frequency: 1.5
  knee_phase_shift: 0.1
  duty_factor_front: 0.55
  duty_factor_hind: 0.55
  overswing: 0.1
space:  # the campaign's search box (task.space takes these unless set)
  hip_offset: [-8.0, 8.0]
  hip_amplitude: [5.0, 20.0]
  duty_factor_front: [0.35, 0.65]
  duty_factor_hind: [0.35, 0.65]
  knee_phase_shift: [-0.6283185307179586, 0.6283185307179586]
  overswing: [-0.6283185307179586, 0.6283185307179586]
control:  # the joint loops (control.* take these unless set), gains at the joint
  hip_pid: {kp: 60.0, ki: 0.0, kd: 1.5, integral_limit: 0.2}
  knee_pid: {kp: 60.0, ki: 0.0, kd: 1.5, integral_limit: 0.2}
  knee_flex_only: false  # the knee motor drives both ways
  start_frequency: null  # Hz at reset (control.initial.frequency); null: the target, as a free robot in a diagonal stance tips over while the frequency ramps up from 0
