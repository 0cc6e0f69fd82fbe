"""``control.*``: the controller's structured config, and what both engines (the readable
:mod:`morti_lab.control.controller` and the compiled :mod:`morti_lab.control.compiled`) derive
from it and from the CPG parameters: the smoothed parameters (S13) in one order, their rates, and
their values in controller units. Both engines import this module; it imports neither.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from morti_lab.config import RangeError, check_choice, check_range, defaults_from
from morti_lab.control.pid import PidGains
from morti_lab.cpg.params import DUTY_FACTOR, FREQUENCY, PARAMETERS, PER_LEG_NAMES, CpgParams
from morti_lab.cpg.trajectories import TWO_PI

ENGINES = ("compiled", "python")
"""``control.engine``: the compiled tick (morti_lab.control.compiled) or the readable one."""
SMOOTHED_NAMES = (*PER_LEG_NAMES, DUTY_FACTOR.name, "omega", "phase_offset")
"""The smoothed parameters (S13), in the row order of the compiled kernels: the per-leg CPG
parameters (:data:`morti_lab.cpg.params.PER_LEG`) and the duty factor under their own names,
``omega`` = 2πf and the phase offsets ``phase_offset`` ψ (per leg, not paired)."""
PAIRED_NAMES = SMOOTHED_NAMES[:-1]
"""The smoothed parameters with one value per leg pair (FL = FR, HL = HR)."""


@dataclass(frozen=True)
@defaults_from("control/default.yaml", "smoothing")
class SmoothingRates:
    hip_offset: float  # α_hipOffset, 1/s (Table S5)
    hip_amplitude: float  # α_hipAmplitude, 1/s (Table S5)
    knee_amplitude: float  # α_kneeAmplitude, 1/s (Table S5)
    knee_offset: float  # α_kneeOffset, 1/s (not in Table S5: as the other knee angles)
    knee_phase_shift: float  # α_φ,knee, 1/s (Table S5)
    overswing: float  # α_overSwing, 1/s (Table S5)
    duty_factor: float  # α_DutyFactor, 1/s (Table S5)
    frequency: float  # α_f, 1/s (Table S5)
    phase_difference: float  # α_phaseDifference, 1/s (Table S5): gait changes

    def __post_init__(self) -> None:
        for f in fields(self):
            check_range(self, f.name, 0.01, 1000.0)


@dataclass(frozen=True)
@defaults_from("control/default.yaml", "initial")
class InitialParams:
    hip_offset: float | None  # deg at reset; null: start at the target
    hip_amplitude: float | None  # deg at reset: 0 starts from standing still
    knee_amplitude: float | None  # deg at reset: 0 starts from standing still
    knee_offset: float | None  # deg at reset; null: start at the target
    knee_phase_shift: float | None  # δ_φ,knee at reset; null: start at the target
    overswing: float | None  # rad at reset; null: start at the target
    duty_factor: float | None  # D at reset; null: start at the target
    frequency: float | None  # Hz at reset: 0 starts from standing still

    def __post_init__(self) -> None:
        check_range(self, "hip_amplitude", 0.0, 45.0)
        check_range(self, "knee_amplitude", 0.0, 90.0)
        check_range(self, "frequency", 0.0, 5.0)
        check_range(self, "duty_factor", 0.05, 0.95)


@dataclass(frozen=True)
@defaults_from("control/default.yaml")
class ControlConfig:
    control_hz: float  # CPG and control loop rate, Hz
    coupling_gain: float  # α_dyn (S2, Table S5): coupling strength of the network, 1/s
    knee_transition: float  # β (S9-S12): knee sigmoids' time constant T = W/(2β)
    knee_lead: float  # share of the knee window W from its ends to the sigmoids' centres
    smoothing: SmoothingRates  # conversion rates α_m of S13 (Table S5)
    initial: InitialParams  # parameter values at reset (standing still)
    hip_pid: PidGains  # hip position loop (S14)
    knee_pid: PidGains  # knee position loop (S15)
    knee_flex_only: bool  # clip knee current to >= 0: the cable drive can only flex
    engine: str  # the tick: compiled (numba) or python (the readable reference)

    def __post_init__(self) -> None:
        check_choice(self, "engine", ENGINES)
        check_range(self, "control_hz", 50.0, 10000.0)
        check_range(self, "coupling_gain", 0.0, 100.0)
        if not 2.0 <= self.knee_transition <= 100.0:
            raise RangeError("knee_transition", self.knee_transition, "must lie in [2, 100]")
        check_range(self, "knee_lead", 0.05, 0.25)

    @property
    def dt(self) -> float:
        """Control period, s."""
        return 1.0 / self.control_hz


def smoothing_rates(smoothing: SmoothingRates) -> dict[str, float]:
    """α_m (1/s) of every smoothed parameter, in :data:`SMOOTHED_NAMES` order."""
    renamed = {"omega": FREQUENCY.name, "phase_offset": "phase_difference"}
    return {name: getattr(smoothing, renamed.get(name, name)) for name in SMOOTHED_NAMES}


def internal_values(
    params: CpgParams, initial: InitialParams | None = None
) -> dict[str, list[float]]:
    """Per-leg smoothed values in controller units (rad, rad/s) from ``params``, or from the
    set fields of ``initial`` when given (``phase_offset`` comes from the gait, not here)."""
    values: dict[str, list[float]] = {}
    for name in (*PER_LEG_NAMES, DUTY_FACTOR.name, FREQUENCY.name):
        if initial is not None:
            chosen = getattr(initial, name)
            if chosen is None:
                continue
            legs = np.full(4, float(chosen))
        else:
            legs = params.per_leg(name).astype(float)
        if name == FREQUENCY.name:
            values["omega"] = (TWO_PI * legs).tolist()
        elif PARAMETERS[name].unit == "deg":
            values[name] = np.radians(legs).tolist()
        else:
            values[name] = legs.tolist()
    return values
