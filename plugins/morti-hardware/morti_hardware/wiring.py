"""Where each device sits on the robot's buses and the constants that turn its counts into
physical units: the one place a lab changes for its own robot.

SPI: bus 0 carries the four motor-driver boards, chip-selected one at a time through the
74HC125 tri-state buffers (their output enables on GPIO lines); bus 1 carries the encoders, the
rail encoder, the ADC and the treadmill bridge, each with its own chip-select line. I2C bus 1
carries the MCP23017 (hall switches) and the TCA9548A with the four FootTiles behind it.
The geometry of the lever, the roller and the zero counts are ASSUMPTIONS of this setup.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MOTOR_BUS = 0
SENSOR_BUS = 1
I2C_BUS = 1

MOTOR_DEVICES = (0, 1, 2, 3)
"""SPI bus 0 device (buffer) per leg: FL, FR, HL, HR."""
KNEE_ENCODERS = (0, 1, 2, 3)
ANKLE_ENCODERS = (4, 5, 6, 7)
ROLLER_ENCODER = 8
PITCH_ENCODER = 9
LEVER_ENCODER = 10
RAIL_ENCODER = 11
ADC = 12
TREADMILL = 13
SENSOR_DEVICES = 14

MOTOR_CHIP_SELECT_LINES = (17, 27, 22, 23)
"""GPIO lines (BCM) of the 74HC125 output enables, one per motor board (active low)."""
SENSOR_CHIP_SELECT_LINES = (5, 6, 12, 13, 16, 19, 20, 21, 24, 25, 26, 4, 18, 7)
"""GPIO lines (BCM) of the sensor bus's chip selects, device 0..13 (active low)."""
GPIO_CHIP = "/dev/gpiochip0"
SPI_HZ = 2_000_000
I2C_HZ = 400_000


@dataclass(frozen=True)
class Geometry:
    """Counts to units. ASSUMPTION: zero counts, signs and the lever's and roller's sizes."""

    knee_zero_counts: int = 2048  # AEAT-8800 count at the knee's zero (straight leg)
    ankle_zero_counts: int = 2048  # AEAT-8800 count at the ankle's zero
    knee_sign: float = 1.0  # +1: counts grow with knee flexion
    ankle_sign: float = 1.0  # +1: counts grow with ankle flexion
    pitch_zero_counts: int = 2048  # lever pitch encoder count at level body
    lever_zero_counts: int = 2048  # lever encoder count with the lever horizontal
    lever_length_m: float = 0.6  # pivot to body, m
    lever_pivot_height_m: float = 0.25  # pivot height above the belt, m
    roller_radius_m: float = 0.03  # treadmill roller carrying the speed encoder, m
    hall_hip_angle_deg: float = -2.0  # hip angle at which its hall switch turns on, moving back
    hall_width_deg: float = 4.0  # the switch stays on this far further back, deg

    def counts_to_angle(self, counts: int, zero: int, sign: float = 1.0) -> float:
        """rad in [-π, π) from a 12-bit count."""
        delta = (counts - zero + 2048) % 4096 - 2048
        return sign * delta * 2.0 * math.pi / 4096

    def angle_to_counts(self, angle: float, zero: int, sign: float = 1.0) -> int:
        return int(round(zero + sign * angle * 4096 / (2.0 * math.pi))) % 4096

    def lever_height(self, angle: float) -> float:
        """Body height (m) from the lever angle (rad, up positive)."""
        return self.lever_pivot_height_m + self.lever_length_m * math.sin(angle)

    def lever_angle(self, height: float) -> float:
        ratio = (height - self.lever_pivot_height_m) / self.lever_length_m
        return math.asin(max(-1.0, min(1.0, ratio)))


GEOMETRY = Geometry()
