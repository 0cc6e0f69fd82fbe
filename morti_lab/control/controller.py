"""The closed-loop CPG controller: oscillator network (S1-S2), reflexes (S16-S17, supplement S3),
trajectories (S3-S12), smooth parameter transitions (S13) and joint PID loops (S14-S15).

``Controller(params, gait, reflexes, control, motor)``; ``reset(seed, initial_phases)``;
``controller(obs) -> Command`` once per control period; ``set_params`` / ``set_gait`` move the
targets of S13. After each tick ``phase``, ``warped_phase``, ``hip_des``, ``knee_des`` (rad) and
``reflex_active[name]`` (bool (4,)) hold the tick's values. A tick allocates no arrays.
:func:`make_controller` picks the engine: this one or :mod:`morti_lab.control.compiled`, which
shares :mod:`morti_lab.control.config` with it and never imports this module.
"""

from __future__ import annotations

import importlib.util
import logging
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from morti_lab.backends.base import Command, Observation
from morti_lab.config import Section
from morti_lab.control.config import (
    PAIRED_NAMES,
    ControlConfig,
    InitialParams,
    SmoothingRates,
    internal_values,
    smoothing_rates,
)
from morti_lab.control.motor import MotorConstants
from morti_lab.control.pid import JointPid
from morti_lab.cpg.gaits import GaitConfig
from morti_lab.cpg.network import PhaseNetwork
from morti_lab.cpg.params import CpgParams
from morti_lab.cpg.smoothing import Smoother
from morti_lab.cpg.trajectories import TWO_PI, KneeTiming, Warp, hip_angle, knee_angle, warp_phase
from morti_lab.reflexes.base import LegState, Reflex, recorded_reflex_names

__all__ = ["ControlConfig", "Controller", "InitialParams", "MotorConstants", "SmoothingRates",
           "make_controller"]

PAIRS = (0, 2)
"""First leg of each pair (FL of FL, FR; HL of HL, HR) that shares its CPG parameters."""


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
        self._smoother = Smoother(smoothing_rates(control.smoothing), self.dt,
                                  paired=PAIRED_NAMES)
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
        for name, values in internal_values(params).items():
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
        initial = internal_values(self.params, self.control.initial)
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
    reflex brings its kernel (:attr:`~morti_lab.reflexes.base.Reflex.kernel`), else this
    module's :class:`Controller` (said once in the log)."""
    if control.engine == "compiled":
        if importlib.util.find_spec("numba") is None:
            _say_once("control.engine=compiled needs numba (pip install 'morti-lab[compiled]'): "
                      "running the python engine")
        else:
            from morti_lab.control.compiled import CompiledController, without_kernel

            made = {name: section.create() for name, section in reflexes.items()}
            missing = without_kernel(made)
            if not missing:
                return CompiledController(params, gait, made, control, motor)
            _say_once(f"reflexes {', '.join(missing)} have no compiled kernel: "
                      "running the python engine")
    return Controller(params, gait, reflexes, control, motor)
