# The Morti keys that Table S1 does not give and task=calibrate may fit (docs/robot.md).
# Each: range [low, high] in the key's units and why it is free. Table S1's keys are never free.
free:
  robot.leg.femur_angle:
    range: [12.0, 22.0]  # deg
    why: the zig-zag posture of Fig. 1 and 3; not in Table S1
  robot.body.pitch_inertia:
    range: [0.03, 0.08]  # kg m^2
    why: eight motors near the shoulders and hips and the plate; not in the paper
  robot.leg.femur_mass:
    range: [0.08, 0.2]  # kg; the body takes up the difference (total 3.6 kg)
    why: the mass split between body and legs is not in the paper
  robot.springs.knee_preload:
    range: [0.0, 10.0]  # deg
    why: the knee spring's pretension on its cam is not in Table S1
  robot.foot.friction:
    range: [0.6, 1.0]
    why: Vytaflex rubber on a treadmill belt; not measured in the paper
  robot.foot.pressure_time_constant:
    range: [0.005, 0.02]  # s
    why: the FootTile dome's lag behind the normal force is not in the paper
totals:  # Table S1's totals hold: the named key takes up what the free keys change
  mass: robot.body.mass  # 3.6 kg in all
  leg_length: robot.leg.foot_length  # 408 mm per leg
