"""Backends: where rollouts run. base.py holds the protocol (Observation, Command, Backend), which
the controller uses too; the simulator modules (mujoco.py, pybullet.py) are imported when their
backend is first looked up in the registry, and each imports its simulator when it is built."""
