"""Backends: where rollouts run (base.py holds the protocol). Importing this package registers
the built-in ``mujoco`` and ``pybullet`` backends; each simulator is imported when a backend is
built."""

from morti_lab.backends import mujoco, pybullet  # noqa: F401
