"""The closed-loop CPG controller: oscillator network (S1-S2), reflexes (S16-S17, supplement S3),
trajectories (S3-S12), smooth parameter transitions (S13) and joint PID loops (S14-S15).

``Controller(params, gait, reflexes, control, motor)``; ``reset(seed, initial_phases)``;
``controller(obs) -> Command`` once per control period; ``set_params`` / ``set_gait`` move the
targets of S13. After each tick ``phase``, ``warped_phase``, ``hip_des``, ``knee_des`` (rad) and
``reflex_active[name]`` (bool (4,)) hold the tick's values. A tick allocates no arrays.
"""

from __future__ import annotations

import importlib.util
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from morti_lab.backends.base import Command, Observation
from morti_lab.config import RangeError, Section, check_choice, check_range, defaults_from
from morti_lab.control.motor import MotorConstants
from morti_lab.control.pid import JointPid, PidGains
from morti_lab.cpg.gaits import GaitConfig
from morti_lab.cpg.network import PhaseNetwork
from morti_lab.cpg.params import CpgParams
from morti_lab.cpg.smoothing import Smoother
from morti_lab.cpg.trajectories import TWO_PI, KneeTiming, Warp, hip_angle, knee_angle, warp_phase
from morti_lab.reflexes.base import LegState, Reflex, recorded_reflex_names

ENGINES = ("compiled", "python")
"""``control.engine``: the compiled tick (morti_lab.control.compiled) or this module's."""
PAIRS = (0, 2)
"""First leg of each pair (FL of FL, FR; HL of HL, HR) that shares its CPG parameters."""
SMOOTHED_AS_CONFIGURED = (
    "hip_offset", "hip_amplitude", "knee_amplitude", "knee_offset", "knee_phase_shift",
    "overswing", "duty_factor",
)
"""Parameters smoothed under their own names (plus ``omega`` = 2πf and ``phase_offset`` ψ)."""
ANGLES = ("hip_offset", "hip_amplitude", "knee_amplitude", "knee_offset", "overswing")
"""Parameters configured in degrees (overswing in rad) that the controller keeps in rad."""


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


class Controller:
    """CPG + reflexes + PID for the four legs (FL, FR, HL, HR), independent of the backend."""

    def __init__(
        self,
        params: CpgParams,
        gait: GaitConfig,
        reflexes: dict[str, Section],
        control: ControlConfig,
        motor: MotorConstants,
    ) -> None:
        self.control = control
        self.motor = motor
        self.dt = control.dt
        self.legs = LegState()
        self.reflexes: dict[str, Reflex] = {
            name: section.create() for name, section in reflexes.items()
        }
        self.reflex_active: dict[str, np.ndarray] = {
            name: np.zeros(4, dtype=bool) for name in recorded_reflex_names(self.reflexes)
        }
        """Per-leg activity of every recorded reflex (:func:`recorded_reflex_names`: the
        built-ins and the enabled ones; all False for a built-in one left off)."""
        for name, reflex in self.reflexes.items():
            self.reflex_active[name] = reflex.active
        self._reflex_list = list(self.reflexes.values())
        self.phase = np.zeros(4)
        """Oscillator phases φ (S1-S2), rad in [0, 2π)."""
        self.warped_phase = np.zeros(4)
        """Warped phases ϕ (S3), rad: stance [0, π), swing [π, 2π)."""
        self.hip_des = np.zeros(4)
        """Θ_hip,des (S5), rad."""
        self.knee_des = np.zeros(4)
        """Θ_knee,des (S6) plus reflex flexion, rad."""
        self.command = Command()
        self.time = 0.0
        """Seconds since :meth:`reset`."""
        self._ticks = 0
        rates = {name: getattr(control.smoothing, name) for name in SMOOTHED_AS_CONFIGURED}
        rates["omega"] = control.smoothing.frequency
        rates["phase_offset"] = control.smoothing.phase_difference
        self._smoother = Smoother(rates, self.dt, paired=(*SMOOTHED_AS_CONFIGURED, "omega"))
        self._value = self._smoother.value
        self._network = PhaseNetwork(gait.coupling_matrix(), control.coupling_gain)
        # CpgParams gives one value per leg pair (front, hind): the legs of a pair share these.
        front_warp, hind_warp = Warp(0.5), Warp(0.5)
        front_knee, hind_knee = (
            KneeTiming(0.0, 0.0, control.knee_transition, control.knee_lead) for _ in range(2)
        )
        self._warps = [front_warp, front_warp, hind_warp, hind_warp]
        self._knee = [front_knee, front_knee, hind_knee, hind_knee]
        self._hip_pid = JointPid(
            control.hip_pid, motor.hip_torque_per_amp, motor.hip_max_current, self.dt
        )
        self._knee_pid = JointPid(
            control.knee_pid,
            motor.knee_torque_per_amp,
            motor.knee_max_current,
            self.dt,
            min_current=0.0 if control.knee_flex_only else None,
            feedforward_per_rad=motor.knee_spring_current_per_rad,
        )
        self._hip = [0.0] * 4
        self._knee_angle = [0.0] * 4
        self._hip_enabled_sent = [True] * 4
        self.params = params
        self.gait = gait
        self.set_params(params)
        self.set_gait(gait)
        self.reset()

    # -- targets (S13) -------------------------------------------------------------------------

    def set_params(self, params: CpgParams) -> None:
        """New desired CPG parameters; the running values follow with the rates of S13."""
        self.params = params
        for name, values in _internal(params).items():
            self._smoother.set_target(name, values)

    def set_gait(self, gait: GaitConfig) -> None:
        """New desired phase offsets (the coupling C stays); Φ follows with α_phaseDifference."""
        self.gait = gait
        current = self._value["phase_offset"]
        wanted = [TWO_PI * offset for offset in gait.phase_offsets]
        # Move each offset the short way round.
        self._smoother.set_target(
            "phase_offset",
            [current[leg] + math.remainder(wanted[leg] - current[leg], TWO_PI) for leg in range(4)],
        )

    # -- rollout -------------------------------------------------------------------------------

    def reset(self, seed: int = 0, initial_phases: Sequence[float] | None = None) -> None:
        """Start a rollout from standing still: parameters at ``control.initial`` (or their
        targets), phases ``initial_phases`` (rad) or uniformly random from ``seed``."""
        smoother = self._smoother
        initial = _internal(self.params, self.control.initial)
        for name in smoother.value:
            smoother.jump(name, initial.get(name, smoother.target[name]))
        self._apply(tuple(smoother.value))
        if initial_phases is None:
            initial_phases = np.random.default_rng(seed).uniform(0.0, TWO_PI, 4)
        if len(initial_phases) != 4:
            raise ValueError(
                f"initial_phases must hold 4 phases (FL, FR, HL, HR), got {initial_phases!r}"
            )
        self._network.reset(initial_phases)
        legs = self.legs
        for leg in range(4):
            self._new_cycle(leg)
            legs.contact[leg] = False
        for reflex in self._reflex_list:
            reflex.reset()
        self.time = 0.0
        self._ticks = 0
        self.command.hip_enabled[:] = True
        self._hip_enabled_sent[:] = [True] * 4
        self._trajectories()
        self._hip_pid.reset(self._hip)
        self._knee_pid.reset(self._knee_angle)
        self.command.hip_current[:] = 0.0
        self.command.knee_current[:] = 0.0

    def __call__(self, obs: Observation) -> Command:
        """One control period: reflexes → network → trajectories → PID; returns :attr:`command`."""
        legs = self.legs
        legs.contact = obs.contact.tolist()
        rate = legs.phase_rate
        rate[0] = rate[1] = rate[2] = rate[3] = 1.0
        for reflex in self._reflex_list:
            reflex.update(legs)
        smoother = self._smoother
        if not smoother.settled:
            self._apply(smoother.step())
        network = self._network
        if network.step(self.dt, self._value["omega"], rate):
            wrapped = network.wrapped
            for leg in range(4):
                if wrapped[leg]:
                    self._new_cycle(leg)
        self._ticks += 1
        self.time = self._ticks * self.dt
        self._trajectories()
        hip_enabled = legs.hip_enabled
        self._hip_pid.update(
            self._hip,
            obs.hip_angle.tolist(),
            obs.hip_velocity.tolist(),
            self.command.hip_current,
            hip_enabled,
        )
        self._knee_pid.update(
            self._knee_angle,
            obs.knee_angle.tolist(),
            obs.knee_velocity.tolist(),
            self.command.knee_current,
        )
        return self.command

    # -- internals -----------------------------------------------------------------------------

    def _trajectories(self) -> None:
        """Phases, warped phases (S3), hip (S5) and knee (S6) targets of every leg from the
        network, into the lists the PID loops read and the arrays a recorder reads."""
        legs, value, network_phase = self.legs, self._value, self._network.phase
        hip_offset, hip_amplitude = value["hip_offset"], value["hip_amplitude"]
        knee_amplitude, knee_offset = value["knee_amplitude"], value["knee_offset"]
        phase_out, warped_out, hip_out, knee_out = (
            self.phase,
            self.warped_phase,
            self.hip_des,
            self.knee_des,
        )
        warped_list, hip, knee, knee_onset, knee_extra = (
            legs.phase,
            self._hip,
            self._knee_angle,
            legs.knee_onset,
            legs.knee_extra,
        )
        hip_enabled, sent, enabled_out = (
            legs.hip_enabled,
            self._hip_enabled_sent,
            self.command.hip_enabled,
        )
        warps, knee_timings = self._warps, self._knee
        warp, hip_target, knee_target = warp_phase, hip_angle, knee_angle
        for leg in range(4):
            phase = phase_out[leg] = network_phase[leg]
            warped = warped_list[leg] = warped_out[leg] = warp(phase, warps[leg])
            timing = knee_timings[leg]
            onset = knee_onset[leg]
            if onset > timing.onset:
                onset = timing.onset
            hip[leg] = hip_out[leg] = hip_target(warped, hip_offset[leg], hip_amplitude[leg])
            knee[leg] = knee_out[leg] = (
                knee_target(warped, onset, timing, knee_amplitude[leg], knee_offset[leg])
                + knee_extra[leg]
            )
            if sent[leg] is not hip_enabled[leg]:
                sent[leg] = enabled_out[leg] = hip_enabled[leg]

    def _apply(self, changed: Sequence[str]) -> None:
        """Recompute what depends on the smoothed parameters that ``changed``."""
        value, legs = self._value, self.legs
        if "duty_factor" in changed:
            duty_factor = value["duty_factor"]
            for first in PAIRS:
                self._warps[first].set(duty_factor[first])
        if "knee_phase_shift" in changed or "overswing" in changed:
            beta, lead = self.control.knee_transition, self.control.knee_lead
            shifts, overswings = value["knee_phase_shift"], value["overswing"]
            for first in PAIRS:
                timing, shift, overswing = self._knee[first], shifts[first], overswings[first]
                timing.set(shift, overswing, beta, lead)
                start, end = (TWO_PI, overswing) if overswing > 0.0 else (TWO_PI + overswing, 0.0)
                early, late = min(timing.onset, math.pi), max(timing.onset, math.pi)
                for leg in (first, first + 1):
                    legs.knee_phase_shift[leg] = shift
                    legs.touchdown_start[leg], legs.touchdown_end[leg] = start, end
                    legs.toe_off_start[leg], legs.toe_off_end[leg] = early, late
        if "phase_offset" in changed:
            self._network.set_phase_offsets(value["phase_offset"])

    def _new_cycle(self, leg: int) -> None:
        """Leg ``leg`` passed 2π: reflex outputs of the last cycle end (S3 C, D)."""
        legs = self.legs
        legs.knee_extra[leg] = 0.0
        legs.hip_enabled[leg] = True
        legs.knee_onset[leg] = math.inf
        for reflex in self._reflex_list:
            reflex.new_cycle(leg)


def _internal(params: CpgParams, initial: InitialParams | None = None) -> dict[str, list[float]]:
    """Per-leg smoothed values in controller units (rad, rad/s) from ``params``, or from the
    set fields of ``initial`` when given."""
    values: dict[str, list[float]] = {}
    for name in (*ANGLES, "knee_phase_shift", "duty_factor", "frequency"):
        if initial is not None:
            chosen = getattr(initial, name)
            if chosen is None:
                continue
            legs = np.full(4, float(chosen))
        else:
            legs = params.per_leg(name).astype(float)
        if name == "frequency":
            values["omega"] = (TWO_PI * legs).tolist()
        elif name in ANGLES and name != "overswing":
            values[name] = np.radians(legs).tolist()
        else:
            values[name] = legs.tolist()
    return values


_log = logging.getLogger(__name__)
_SAID: set[str] = set()


def _say_once(message: str) -> None:
    if message not in _SAID:
        _SAID.add(message)
        _log.info(message)


def make_controller(
    params: CpgParams,
    gait: GaitConfig,
    reflexes: dict[str, Section],
    control: ControlConfig,
    motor: MotorConstants,
) -> Controller | Any:
    """The controller of ``control.engine``: the compiled one where numba is installed and every
    reflex is a built-in one, else this module's :class:`Controller` (said once in the log)."""
    if control.engine == "compiled":
        if importlib.util.find_spec("numba") is None:
            _say_once("control.engine=compiled needs numba (pip install 'morti-lab[compiled]'): "
                      "running the python engine")
        else:
            from morti_lab.control.compiled import CompiledController, compiled_reflexes

            made = {name: section.create() for name, section in reflexes.items()}
            if compiled_reflexes(made):
                return CompiledController(params, gait, made, control, motor)
            others = sorted(name for name, reflex in made.items()
                            if type(reflex).__module__.split(".")[:2] != ["morti_lab", "reflexes"])
            _say_once(f"reflexes {', '.join(others) or sorted(made)} have no compiled tick: "
                      "running the python engine")
    return Controller(params, gait, reflexes, control, motor)
