"""Motor constants the joint controller needs (S14-S15): torque constants, gears, current
limits and the knee spring the feed-forward compensates. Built from the robot config."""

from __future__ import annotations

from dataclasses import dataclass

from morti_lab.config import check_range


@dataclass(frozen=True)
class MotorConstants:
    hip_torque_constant: float = 0.083  # k_t of the hip motor, N m/A at the motor
    knee_torque_constant: float = 0.083  # k_t of the knee motor, N m/A at the motor
    hip_gear: float = 5.0  # hip gear ratio (1:5, Table S1)
    knee_gear: float = 12.0  # knee cable-drive ratio (1:12, Table S1)
    hip_max_current: float = 14.94  # A: 6.2 N m at the hip (Table S1) with the defaults above
    knee_max_current: float = 14.96  # A: 14.9 N m at the knee (Table S1) with the defaults above
    knee_spring_stiffness: float = 10890.0  # c_spring, N/m: monoarticular knee spring (Table S1)
    knee_cam_radius: float = 0.030  # r_cam, m: knee spring cam radius (Table S1)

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
