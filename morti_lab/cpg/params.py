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


@dataclass(frozen=True)
class CpgParameter:
    """A CPG parameter: its config name, the paper's symbol (figure labels), its config unit
    and its allowed range."""

    name: str  # config name (``params.<name>``)
    symbol: str  # the paper's symbol, as figures and tables label it
    unit: str  # config unit: "deg" (the controller works in rad), "rad", "Hz" or "" (a share)
    low: float  # smallest allowed value
    high: float  # largest allowed value


PER_LEG = (
    CpgParameter("hip_offset", "Θ_hipOffset", "deg", -45.0, 45.0),
    CpgParameter("hip_amplitude", "Θ_hipAmplitude", "deg", 0.0, 45.0),
    CpgParameter("knee_amplitude", "Θ_kneeAmplitude", "deg", 0.0, 90.0),
    CpgParameter("knee_offset", "Θ_kneeOffset", "deg", -10.0, 60.0),
    CpgParameter("knee_phase_shift", "δ_φ,knee", "", -0.8, 0.8),
    CpgParameter("overswing", "δ_overSwing", "rad", -math.pi / 4, math.pi / 4),
)
"""The parameters with a value per leg: one for all legs, ``*_front`` / ``*_hind`` for a leg
pair. The one list of them: the controllers' smoothed values and the compiled kernel's rows
(:data:`morti_lab.control.config.SMOOTHED_NAMES`), their units and the figures' labels derive
from it, in this order."""
DUTY_FACTOR = CpgParameter("duty_factor", "D", "", 0.05, 0.95)
"""The duty factor: always per leg pair (``duty_factor_front`` / ``duty_factor_hind``)."""
FREQUENCY = CpgParameter("frequency", "f", "Hz", 0.05, 5.0)
"""The stride frequency: one for all legs."""
PARAMETERS = {p.name: p for p in (*PER_LEG, DUTY_FACTOR, FREQUENCY)}
"""Every parameter that :meth:`CpgParams.per_leg` gives, by name."""
PER_LEG_NAMES = tuple(p.name for p in PER_LEG)
"""The names of :data:`PER_LEG`, in its order."""


def symbol(name: str) -> str:
    """The paper's symbol of the CPG parameter ``name`` for labels; a leg pair's value
    (``duty_factor_front``) gets the pair as subscript (``D_front``)."""
    for suffix in ("_front", "_hind"):
        if name.endswith(suffix) and name.removesuffix(suffix) in PARAMETERS:
            return PARAMETERS[name.removesuffix(suffix)].symbol + suffix
    if name not in PARAMETERS:
        raise KeyError(f"unknown CPG parameter {name!r}; known: {', '.join(PARAMETERS)}")
    return PARAMETERS[name].symbol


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
        for parameter in PER_LEG:
            for suffix in ("", "_front", "_hind"):
                check_range(self, parameter.name + suffix, parameter.low, parameter.high)
        check_range(self, FREQUENCY.name, FREQUENCY.low, FREQUENCY.high)
        low, high = DUTY_FACTOR.low, DUTY_FACTOR.high
        for name in ("duty_factor_front", "duty_factor_hind"):
            value = getattr(self, name)
            if not low <= value <= high:
                raise RangeError(
                    name, value, f"must lie in [{low:g}, {high:g}] (stance share of the cycle)"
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


def _check_fields() -> None:
    """CpgParams holds every parameter of :data:`PER_LEG` with its ``_front`` / ``_hind``
    overrides (and the duty factors'), and no override that :data:`PER_LEG` lacks."""
    names = {f.name for f in fields(CpgParams)}
    overrides = {name for name in names if name.endswith(("_front", "_hind"))}
    wanted = {n + s for n in (*PER_LEG_NAMES, DUTY_FACTOR.name) for s in ("_front", "_hind")}
    if overrides != wanted or not set(PER_LEG_NAMES) <= names:
        raise TypeError(f"CpgParams and PER_LEG disagree: CpgParams lacks "
                        f"{sorted(wanted - overrides) or sorted(set(PER_LEG_NAMES) - names)}, "
                        f"PER_LEG lacks {sorted(overrides - wanted)}")


_check_fields()
