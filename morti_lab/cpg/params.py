"""CPG parameters p_m of Table S2 as a structured config (``params.*`` on the command line).

Angles are in degrees, phase shifts in radians, frequency in Hz. One value serves all legs
(the paper's symmetry in trot) unless a ``*_front`` / ``*_hind`` value is given; duty factors
are always given per leg pair, as in the paper's optimisation (III-E).
Defaults are the paper's simulation optimum (Table S6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from morti_lab.config import RangeError, check_range, defaults_from

FRONT = np.array([True, True, False, False])
"""Which legs (FL, FR, HL, HR) are front legs."""

PER_LEG_NAMES = (
    "hip_offset",
    "hip_amplitude",
    "knee_amplitude",
    "knee_offset",
    "knee_phase_shift",
    "overswing",
)


@dataclass(frozen=True)
@defaults_from("config.yaml", "params")
class CpgParams:
    hip_offset: float  # Θ_hipOffset, deg: hip angle at the middle of the swing arc (S5)
    hip_amplitude: float  # Θ_hipAmplitude, deg: half the hip swing arc (S5)
    knee_amplitude: float  # Θ_kneeAmplitude, deg: knee flexion during swing (S6)
    knee_offset: float  # Θ_kneeOffset, deg: knee flexion at stance, the extended leg (S6)
    frequency: float  # f, Hz: stride frequency (S2)
    knee_phase_shift: float  # δ_φ,knee: flexion onset after toe-off, share of swing (S7)
    duty_factor_front: float  # D of the front legs: stance share of the cycle (S3-S4)
    duty_factor_hind: float  # D of the hind legs (S3-S4)
    overswing: float  # δ_overSwing, rad of warped phase: knee extended by 2π + δ (S11)
    hip_offset_front: float | None = None  # deg: front-leg hip offset (default: hip_offset)
    hip_offset_hind: float | None = None  # deg: hind-leg hip offset (default: hip_offset)
    hip_amplitude_front: float | None = None  # deg: front-leg hip amplitude
    hip_amplitude_hind: float | None = None  # deg: hind-leg hip amplitude
    knee_amplitude_front: float | None = None  # deg: front-leg knee amplitude
    knee_amplitude_hind: float | None = None  # deg: hind-leg knee amplitude
    knee_offset_front: float | None = None  # deg: front-leg knee offset
    knee_offset_hind: float | None = None  # deg: hind-leg knee offset
    knee_phase_shift_front: float | None = None  # front-leg knee phase shift (share of the swing)
    knee_phase_shift_hind: float | None = None  # hind-leg knee phase shift (share of the swing)
    overswing_front: float | None = None  # rad: front-leg overswing
    overswing_hind: float | None = None  # rad: hind-leg overswing

    def __post_init__(self) -> None:
        for suffix in ("", "_front", "_hind"):
            check_range(self, "hip_offset" + suffix, -45.0, 45.0)
            check_range(self, "hip_amplitude" + suffix, 0.0, 45.0)
            check_range(self, "knee_amplitude" + suffix, 0.0, 90.0)
            check_range(self, "knee_offset" + suffix, -10.0, 60.0)
            check_range(self, "knee_phase_shift" + suffix, -0.8, 0.8)
            check_range(self, "overswing" + suffix, -math.pi / 4, math.pi / 4)
        check_range(self, "frequency", 0.05, 5.0)
        for name in ("duty_factor_front", "duty_factor_hind"):
            value = getattr(self, name)
            if not 0.05 <= value <= 0.95:
                raise RangeError(
                    name, value, "must lie in [0.05, 0.95] (stance share of the cycle)"
                )
        for suffix in ("_front", "_hind"):
            self._check_knee_window(suffix)

    def _check_knee_window(self, suffix: str) -> None:
        """The knee must flex after the extension that ends at touchdown + δ_overSwing and have
        at least π/4 of warped phase for flexion and extension (docs/cpg.md, S7-S11)."""
        shift_name = "knee_phase_shift" + suffix
        if getattr(self, shift_name) is None:
            shift_name = "knee_phase_shift"
        shift = getattr(self, shift_name)
        overswing = getattr(self, "overswing" + suffix)
        if overswing is None:
            overswing = self.overswing
        onset = math.pi * (1.0 + shift)
        if (
            onset - max(overswing, 0.0) < math.pi / 8
            or 2 * math.pi + overswing - onset < math.pi / 4
        ):
            raise RangeError(
                shift_name,
                shift,
                f"with overswing={overswing:g} the knee has no room to flex and extend: need "
                f"π(1 + {shift_name}) ≥ max(overswing, 0) + π/8 and "
                f"π(1 − {shift_name}) + overswing ≥ π/4",
            )

    def per_leg(self, name: str) -> np.ndarray:
        """Values of parameter ``name`` for the four legs (FL, FR, HL, HR), in config units."""
        if name == "duty_factor":
            return np.where(FRONT, self.duty_factor_front, self.duty_factor_hind)
        if name == "frequency":
            return np.full(4, self.frequency)
        if name not in PER_LEG_NAMES:
            raise KeyError(f"unknown CPG parameter {name!r}")
        common = getattr(self, name)
        front = getattr(self, name + "_front")
        hind = getattr(self, name + "_hind")
        return np.where(FRONT, common if front is None else front, common if hind is None else hind)

    def as_dict(self) -> dict[str, float]:
        """The parameters that are set, by config name (``None`` overrides left out)."""
        return {
            f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None
        }
