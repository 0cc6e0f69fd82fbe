# The rig's non-idealities that task=calibrate fits against the paper's hardware rollouts
# (task.target=paper_hardware, docs/sim2real.md), the ideal model (conf/robot/morti.yaml) fixed.
# Each: range [low, high] in the key's units and why it is free; integer: rounded to whole ticks.
free:
  robot.rig.rail_friction_n:
    range: [0.0, 6.0]  # N
    why: the boom's carriage slides on a rail whose friction the paper does not give
  robot.rig.joint_coulomb_nm:
    range: [0.0, 0.4]  # N m
    why: the gearboxes' and bearings' dry friction is not in the paper
  robot.rig.backlash_deg:
    range: [0.0, 3.0]  # deg at the joint
    why: the hip and knee gearboxes' play is not in the paper (Results name it as one gap)
  robot.rig.contact_loss_rate_hz:
    range: [0.0, 1.0]  # 1/s per foot
    why: the hardware shows contact losses after touchdown (Fig. S3); their rate is not measured
  robot.rig.contact_loss_s:
    range: [0.004, 0.06]  # s: one to fifteen 250 Hz contact samples
    why: how long a FootTile reads no contact in a loss is not measured
  robot.rig.sensor_latency_ticks:
    range: [0, 2]  # control ticks of 2 ms
    why: the Raspberry Pi's bus and sensor polling delay is not in the paper
    integer: true
totals: {}  # the ideal model's totals are untouched: no rig key changes them
