# MuJoCo: 1 kHz physics, 500 Hz control, 250 Hz FootTile contact sampling (paper III-B).
name: mujoco
timestep: 0.001  # s, physics step (1 kHz)
control_substeps: 2  # physics steps per control step (500 Hz control)
contact_substeps: 4  # physics steps per FootTile sample (250 Hz), held in between
integrator: Euler  # Euler, implicitfast, implicit or RK4 (Euler: same result, faster; docs/rollout.md)
solver: Newton  # constraint solver: Newton, CG or PGS
iterations: 20  # constraint solver iterations per physics step
ls_iterations: 10  # line-search iterations per solver iteration
cone: pyramidal  # friction cone: pyramidal or elliptic
contact_timeconst: 0.01  # s, contact softness (solref time constant) of the FootTile domes
contact_dampratio: 1.0  # contact damping ratio (solref)
max_speed: 100.0  # m/s or rad/s: a faster generalised velocity ends the rollout as diverged
