"""The FootTile contact sensor (S1), shared by the simulated backends: the dome's normal force
F_n (N) passes a first-order lag (``pressure_time_constant``), the pressure reads
p = p_idle + gain·F_n (kPa) and the binary contact is p above the threshold (100 kPa). Backends
feed the simulator's normal force every control step and sample at the contact rate.
"""

from __future__ import annotations

import numpy as np

from morti_lab.robots.morti import FootConfig


class FootTile:
    """The four feet's pressure-and-threshold model over preallocated arrays."""

    def __init__(self, foot: FootConfig, control_dt: float) -> None:
        self.idle_pressure = foot.idle_pressure
        self.pressure_gain = foot.pressure_gain
        self.threshold = foot.contact_threshold
        self.force = np.zeros(4)
        """N: the lagged normal force of each dome."""
        self._change = np.zeros(4)
        self._lag_step = control_dt / (foot.pressure_time_constant + control_dt)

    def reset(self, normal_force: np.ndarray) -> None:
        """Start the lag at ``normal_force`` (N) without delay."""
        self.force[:] = normal_force

    def update(self, normal_force: np.ndarray) -> None:
        """One control step of the lag towards the simulator's ``normal_force`` (N)."""
        change = self._change
        np.subtract(normal_force, self.force, out=change)
        change *= self._lag_step
        self.force += change

    def sample(self, pressure: np.ndarray, contact: np.ndarray) -> None:
        """Pressures (kPa) and contacts of the feet from the lagged forces, in place."""
        np.multiply(self.force, self.pressure_gain, out=pressure)
        pressure += self.idle_pressure
        np.greater(pressure, self.threshold, out=contact)
