"""The oscillator network (S1-S2) with the phase-velocity modulation of the reflexes (S16-S17).

φ̇_j = r_j·(2πf_j + Σ_k α_dyn·C_jk·sin(φ_k − φ_j − Φ_jk)), integrated by explicit Euler at the
control rate, where r_j = δ_decay^b is the deceleration factor of S17 (1 without feedback).
Phases are plain floats in [0, 2π), FL, FR, HL, HR; a wrap past 2π is the nominal touchdown.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

TWO_PI = 2.0 * math.pi


class PhaseNetwork:
    """Four coupled phase oscillators; :meth:`step` advances them by one control period."""

    def __init__(self, coupling: np.ndarray, coupling_gain: float) -> None:
        coupling = np.asarray(coupling, dtype=float)
        if coupling.shape != (4, 4):
            raise ValueError(f"coupling must be 4x4, got shape {coupling.shape}")
        self.phase = [0.0] * 4
        """φ_j in [0, 2π)."""
        self.velocity = [0.0] * 4
        """φ̇_j of the last step (rad/s)."""
        self.wrapped = [False] * 4
        """Which legs passed 2π (touchdown) in the last step."""
        # Each linked pair (j < k) shares one sine: s = sin(φ_k − φ_j − Φ_jk) drives j by
        # +α·C_jk·s and k by −α·C_kj·s, because Φ_kj = −Φ_jk.
        # Each link is [j, k, α·C_jk, α·C_kj, Φ_jk].
        self._links = [
            [
                j,
                k,
                coupling_gain * float(coupling[j, k]),
                coupling_gain * float(coupling[k, j]),
                0.0,
            ]
            for j in range(4)
            for k in range(j + 1, 4)
            if coupling[j, k] or coupling[k, j]
        ]

    def set_phase_offsets(self, offsets: Sequence[float]) -> None:
        """Φ_jk = ψ_k − ψ_j from per-leg offsets ψ (rad): antisymmetric by construction."""
        for link in self._links:
            link[4] = offsets[link[1]] - offsets[link[0]]

    def reset(self, phases: Sequence[float]) -> None:
        """Start from ``phases`` (rad, wrapped into [0, 2π))."""
        for leg in range(4):
            self.phase[leg] = float(phases[leg]) % TWO_PI
            self.velocity[leg] = 0.0
            self.wrapped[leg] = False

    def step(self, dt: float, omega: Sequence[float], rate: Sequence[float]) -> bool:
        """Advance by ``dt`` with angular frequencies ``omega`` = 2πf and deceleration factors
        ``rate`` (S17); returns whether any leg wrapped (see :attr:`wrapped`)."""
        phase, velocity, wrapped = self.phase, self.velocity, self.wrapped
        velocity[0], velocity[1], velocity[2], velocity[3] = omega
        sin = math.sin
        for j, k, gain_j, gain_k, difference in self._links:
            s = sin(phase[k] - phase[j] - difference)
            velocity[j] += gain_j * s
            velocity[k] -= gain_k * s
        any_wrapped = False
        for leg in range(4):
            velocity[leg] *= rate[leg]
            value = phase[leg] + dt * velocity[leg]
            if value >= TWO_PI:
                value -= TWO_PI
                wrapped[leg] = any_wrapped = True
            else:
                wrapped[leg] = False
                if value < 0.0:
                    value += TWO_PI
            phase[leg] = value
        return any_wrapped
