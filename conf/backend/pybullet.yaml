# PyBullet (the paper's simulator): 1 kHz physics, 500 Hz control, 250 Hz FootTile sampling (III-B).
name: pybullet
timestep: 0.001  # s, physics step (1 kHz)
control_substeps: 2  # physics steps per control step (500 Hz control)
contact_substeps: 4  # physics steps per FootTile sample (250 Hz), held in between
solver_iterations: 50  # Bullet's constraint solver iterations per physics step (at most)
solver_residual: 1.0e-7  # the solver stops once every constraint's velocity error is below this
cone: pyramidal  # friction cone: pyramidal (as the MuJoCo backend) or elliptic
erp: 0.2  # error reduction of joint limits: share of a violation corrected per step
contact_erp: 0.2  # error reduction of rigid contacts (the body's box; the domes are compliant)
armature: rotor  # motor armature: rotor (virtual rotors geared to the joints, as MuJoCo's) or link (folded in)
contact_stiffness: 5.0e4  # N/m, compliant dome contact (0: Bullet's rigid contact)
contact_damping: 1000.0  # N s/m, damping of the compliant dome contact
stop_stiffness: 100.0  # N m/rad, the parallel mechanism's stop (MuJoCo's soft tendon limit)
stop_damping: 0.1  # N m s/rad, damping of that stop while it is engaged
max_speed: 100.0  # m/s or rad/s: a faster generalised velocity ends the rollout as diverged
