"""Motor constants the joint controller needs (S14-S15): torque constants, gears, current
limits and the knee spring the feed-forward compensates. Built from the robot config
(:meth:`MotorConstants.from_robot`), which holds the numbers: no defaults here."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from morti_lab.config import check_range


@dataclass(frozen=True)
class MotorConstants:
    hip_torque_constant: float  # k_t of the hip motor, N m/A at the motor
    knee_torque_constant: float  # k_t of the knee motor, N m/A at the motor
    hip_gear: float  # hip gear ratio
    knee_gear: float  # knee cable-drive ratio
    hip_max_current: float  # A: the hip's torque limit at the joint over k_t·i_gear
    knee_max_current: float  # A: the knee's torque limit at the joint over k_t·i_gear
    knee_spring_stiffness: float  # c_spring, N/m: monoarticular knee spring
    knee_cam_radius: float  # r_cam, m: knee spring cam radius

    def __post_init__(self) -> None:
        for name in (
            "hip_torque_constant",
            "knee_torque_constant",
            "hip_gear",
            "knee_gear",
            "hip_max_current",
            "knee_max_current",
            "knee_cam_radius",
        ):
            check_range(self, name, 1e-9, None)
        check_range(self, "knee_spring_stiffness", 0.0, None)

    @classmethod
    def from_robot(cls, robot: Any) -> MotorConstants:
        """The constants of a robot's options (``robot.*``: ``motors`` and ``springs``)."""
        motors, springs = robot.motors, robot.springs
        return cls(
            hip_torque_constant=motors.torque_constant,
            knee_torque_constant=motors.torque_constant,
            hip_gear=motors.hip_gear,
            knee_gear=motors.knee_gear,
            hip_max_current=motors.hip_max_current,
            knee_max_current=motors.knee_max_current,
            knee_spring_stiffness=springs.knee_stiffness * 1000.0,
            knee_cam_radius=springs.knee_cam_radius,
        )

    @classmethod
    def torque_commanded(cls, hip_max_torque: float, knee_max_torque: float) -> MotorConstants:
        """The constants of a robot commanded in joint torque (a file robot): k_t·gear = 1, so
        the loop's "current" is N m, limited to the joints' torques; no knee spring."""
        return cls(hip_torque_constant=1.0, knee_torque_constant=1.0, hip_gear=1.0,
                   knee_gear=1.0, hip_max_current=hip_max_torque,
                   knee_max_current=knee_max_torque, knee_spring_stiffness=0.0,
                   knee_cam_radius=1.0)

    @property
    def hip_torque_per_amp(self) -> float:
        """N m at the hip joint per A: k_t·i_gear."""
        return self.hip_torque_constant * self.hip_gear

    @property
    def knee_torque_per_amp(self) -> float:
        """N m at the knee joint per A: k_t·i_gear."""
        return self.knee_torque_constant * self.knee_gear

    @property
    def knee_spring_current_per_rad(self) -> float:
        """S15: A per rad of knee flexion holding the knee spring: c_spring·r_cam²/(k_t·i_gear)."""
        return self.knee_spring_stiffness * self.knee_cam_radius**2 / self.knee_torque_per_amp
