"""Joint position loops (S14, S15): desired angles → desired motor currents, for four legs.

i = k_p·e + k_d·ė + k_i·Σe·Δt (+ the knee-spring feed-forward of S15), e = Θ_des − Θ; ė uses the
desired angle's finite difference and the measured joint velocity. Gains are configured as joint
stiffness/damping (N m/rad, N m s/rad, N m/(rad s)) and divided by k_t·i_gear to give A/rad.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from morti_lab.config import check_range


@dataclass(frozen=True)
class PidGains:
    """Gains of one joint's loop: no defaults, each loop's are in control/default.yaml."""

    kp: float  # N m/rad at the joint: proportional gain
    ki: float  # N m/(rad s): integral gain
    kd: float  # N m s/rad: derivative gain
    integral_limit: float  # rad·s: anti-windup bound of Σ e·Δt

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "integral_limit"):
            check_range(self, name, 0.0, None)


class JointPid:
    """The PID loop of one joint kind (hip or knee) on all four legs."""

    def __init__(
        self,
        gains: PidGains,
        torque_per_amp: float,
        max_current: float,
        dt: float,
        *,
        min_current: float | None = None,
        feedforward_per_rad: float = 0.0,
    ) -> None:
        self._kp = gains.kp / torque_per_amp
        self._ki = gains.ki / torque_per_amp
        self._kd = gains.kd / torque_per_amp
        self._integral_limit = gains.integral_limit
        self._max = max_current
        self._min = -max_current if min_current is None else min_current
        self._feedforward = feedforward_per_rad
        self._dt = dt
        self._inv_dt = 1.0 / dt
        self._previous = [0.0] * 4
        self._integral = [0.0] * 4

    def reset(self, desired: Sequence[float]) -> None:
        """Start with no integral and ``desired`` as the previous target (no derivative kick)."""
        for leg in range(4):
            self._previous[leg] = float(desired[leg])
            self._integral[leg] = 0.0

    def update(
        self,
        desired: Sequence[float],
        angle: Sequence[float],
        velocity: Sequence[float],
        out: np.ndarray,
        enabled: Sequence[bool] | None = None,
    ) -> None:
        """Write the four desired currents (A) into ``out``; a disabled leg gets 0 A and its
        integral holds."""
        previous, integral = self._previous, self._integral
        kp, ki, kd, feedforward = self._kp, self._ki, self._kd, self._feedforward
        limit, dt, inv_dt = self._integral_limit, self._dt, self._inv_dt
        high, low = self._max, self._min
        for leg in range(4):
            target = desired[leg]
            rate = (target - previous[leg]) * inv_dt
            previous[leg] = target
            if enabled is not None and not enabled[leg]:
                out[leg] = 0.0
                continue
            measured = angle[leg]
            error = target - measured
            total = integral[leg] + error * dt
            total = limit if total > limit else -limit if total < -limit else total
            integral[leg] = total
            current = kp * error + kd * (rate - velocity[leg]) + ki * total + feedforward * measured
            out[leg] = high if current > high else low if current < low else current
