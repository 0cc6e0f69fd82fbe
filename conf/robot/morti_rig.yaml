# Morti with the rig's non-idealities (docs/robot.md, "Non-idealities"): the hardware twin.
# The ideal model is conf/robot/morti.yaml unchanged; rig.* are the values that
# `morti-lab task=calibrate task.target=paper_hardware executor=serial` found (docs/sim2real.md):
# at Table S6's hardware parameters its rollouts give the paper's hardware terms (III-F, Fig. 5b).
defaults:
  - morti
  - _self_
rig:
  backlash_deg: 3.0  # deg, gearbox play at the joint (the calibration's upper bound)
  joint_coulomb_nm: 0.347905672651978  # N m, dry friction of every leg joint
  rail_friction_n: 2.673072765746026  # N, the carriage's friction along the rail
  contact_loss_rate_hz: 0.13212701267401  # 1/s per foot, starts of a contact loss
  contact_loss_s: 0.051121343690979634  # s, each loss (13 contact samples of 4 ms)
  sensor_latency_ticks: 2  # control ticks (4 ms) from a reading to the controller (the upper bound)
