"""Joint control (S14-S15) and the Controller that ties the CPG, the reflexes and the PID loops."""

from morti_lab.control.controller import ControlConfig, Controller
from morti_lab.control.motor import MotorConstants

__all__ = ["ControlConfig", "Controller", "MotorConstants"]
