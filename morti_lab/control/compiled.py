"""``control.engine=compiled``: the Controller's interface over the compiled tick of
:mod:`morti_lab.control.kernels` (numba). Same construction, ``reset``, ``set_params``,
``set_gait``, ``__call__`` and per-tick attributes as the readable reference
:class:`~morti_lab.control.controller.Controller`, whose numbers it reproduces (it does not
import that module); it runs the reflexes that bring their kernel
(:attr:`~morti_lab.reflexes.base.Reflex.kernel`; :func:`without_kernel` names the others).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from morti_lab.backends.base import Command, Observation
from morti_lab.config import Section
from morti_lab.control import kernels as k
from morti_lab.control.config import (
    SMOOTHED_NAMES,
    ControlConfig,
    internal_values,
    smoothing_rates,
)
from morti_lab.control.motor import MotorConstants
from morti_lab.cpg.gaits import GaitConfig
from morti_lab.cpg.params import CpgParams
from morti_lab.cpg.smoothing import transition_ticks
from morti_lab.cpg.trajectories import TWO_PI
from morti_lab.reflexes.base import declared_kernel, recorded_reflex_names

TOLERANCE = 1e-6
"""Where a transition snaps to its target (as :class:`~morti_lab.cpg.smoothing.Smoother`)."""


def without_kernel(reflexes: dict[str, Any]) -> list[str]:
    """The reflexes of ``reflexes`` (name → instance) that the compiled tick cannot run: those
    whose class declares no kernel of :data:`~morti_lab.control.kernels.REFLEX_KERNELS`, and
    every one after the first with the same kernel (the tick runs each kernel once)."""
    seen: set[str] = set()
    missing = []
    for name, reflex in reflexes.items():
        kernel = declared_kernel(reflex)
        if kernel not in k.REFLEX_KERNELS or kernel in seen:
            missing.append(name)
        seen.add(kernel)
    return missing


class CompiledController:
    """CPG + reflexes + PID for the four legs in one compiled call per tick."""

    engine = "compiled"

    def __init__(
        self,
        params: CpgParams,
        gait: GaitConfig,
        reflexes: dict[str, Section] | dict[str, Any],
        control: ControlConfig,
        motor: MotorConstants,
    ) -> None:
        self.control = control
        self.motor = motor
        self.dt = control.dt
        self.reflexes = {
            name: section.create() if isinstance(section, Section) else section
            for name, section in reflexes.items()
        }
        missing = without_kernel(self.reflexes)
        if missing:
            raise ValueError(f"reflexes {', '.join(missing)} have no compiled kernel (or share "
                             "one): the compiled controller cannot run them")
        self.legs = np.zeros((k.LEG_ROWS, 4))
        self.flags = np.zeros((k.FLAG_ROWS, 4), dtype=bool)
        self.counts = np.full(k.COUNT_ENTRIES, -1, dtype=np.int64)
        self.constants = self._constants()
        self.links = self._links(gait.coupling_matrix(), control.coupling_gain)
        self.phase = self.legs[k.PHASE]
        """Oscillator phases φ (S1-S2), rad in [0, 2π)."""
        self.warped_phase = self.legs[k.WARPED]
        """Warped phases ϕ (S3), rad."""
        self.hip_des = self.legs[k.HIP_DES]
        """Θ_hip,des (S5), rad."""
        self.knee_des = self.legs[k.KNEE_DES]
        """Θ_knee,des (S6) plus reflex flexion, rad."""
        self.reflex_active: dict[str, np.ndarray] = {
            name: np.zeros(4, dtype=bool) for name in recorded_reflex_names(self.reflexes)
        }
        """Per-leg activity of every recorded reflex (:func:`recorded_reflex_names`: the
        built-ins and the enabled ones; all False for a built-in one left off)."""
        for name, reflex in self.reflexes.items():
            _, _, activity = k.REFLEX_KERNELS[declared_kernel(reflex)]
            self.reflex_active[name] = self.flags[activity]
        self.command = Command()
        self.params = params
        self.gait = gait
        self.set_params(params)
        self.set_gait(gait)
        self.reset()

    @property
    def time(self) -> float:
        """Seconds since :meth:`reset`."""
        return int(self.counts[k.TICKS]) * self.dt

    def kernel_arguments(self) -> tuple[Any, ...]:
        """The state arrays the kernels' ``tick`` takes first (legs, flags, counts, constants,
        links), for a compiled loop that calls it."""
        return self.legs, self.flags, self.counts, self.constants, self.links

    # -- construction --------------------------------------------------------------------------

    def _constants(self) -> np.ndarray:
        control, motor, dt = self.control, self.motor, self.dt
        c = np.zeros(k.CONSTANTS)
        for p, rate in enumerate(smoothing_rates(control.smoothing).values()):
            c[p] = 1.0 - math.exp(-rate * dt)
        c[k.DT], c[k.INV_DT] = dt, 1.0 / dt
        c[k.BETA], c[k.LEAD_SHARE] = control.knee_transition, control.knee_lead
        hip, knee = control.hip_pid, control.knee_pid
        hip_per_amp, knee_per_amp = motor.hip_torque_per_amp, motor.knee_torque_per_amp
        c[k.HIP_KP:k.HIP_FEEDFORWARD + 1] = (
            hip.kp / hip_per_amp, hip.ki / hip_per_amp, hip.kd / hip_per_amp, hip.integral_limit,
            motor.hip_max_current, -motor.hip_max_current, 0.0)
        c[k.KNEE_KP:k.KNEE_FEEDFORWARD + 1] = (
            knee.kp / knee_per_amp, knee.ki / knee_per_amp, knee.kd / knee_per_amp,
            knee.integral_limit, motor.knee_max_current,
            0.0 if control.knee_flex_only else -motor.knee_max_current,
            motor.knee_spring_current_per_rad)
        for name, reflex in self.reflexes.items():
            kernel = declared_kernel(reflex)
            switch, count, _ = k.REFLEX_KERNELS[kernel]
            values = tuple(float(value) for value in reflex.kernel_constants())
            if len(values) != count:
                raise ValueError(f"reflex {name!r}: its kernel {kernel} takes {count} constants, "
                                 f"its kernel_constants() gives {len(values)}")
            c[switch] = 1.0
            c[switch + 1:switch + 1 + count] = values
        return c

    @staticmethod
    def _links(coupling: np.ndarray, coupling_gain: float) -> np.ndarray:
        """One row per coupled pair j < k: j, k, α·C_jk, α·C_kj, Φ_jk (as PhaseNetwork)."""
        rows = [
            [j, m, coupling_gain * float(coupling[j, m]), coupling_gain * float(coupling[m, j]),
             0.0]
            for j in range(4)
            for m in range(j + 1, 4)
            if coupling[j, m] or coupling[m, j]
        ]
        return np.array(rows, dtype=float).reshape(len(rows), 5)

    # -- targets (S13) -------------------------------------------------------------------------

    def _rows(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        p = SMOOTHED_NAMES.index(name)
        return self.legs[k.SMOOTHED + p], self.legs[k.SMOOTHED + k.N_SMOOTHED + p]

    def _move(self, name: str) -> None:
        """(Re)start the transition of ``name`` from where it is now."""
        p = SMOOTHED_NAMES.index(name)
        value, target = self._rows(name)
        if name != "phase_offset":
            for values in (value, target):
                if values[0] != values[1] or values[2] != values[3]:
                    raise ValueError(f"{name} is paired: FL must equal FR and HL HR, got "
                                     f"{values.tolist()}")
        self.counts[k.LEFT + p] = transition_ticks(value, target, self.constants[p], TOLERANCE)

    def _set_target(self, name: str, values: Sequence[float]) -> None:
        self._rows(name)[1][:] = [float(v) for v in values]
        self._move(name)

    def set_params(self, params: CpgParams) -> None:
        """New desired CPG parameters; the running values follow with the rates of S13."""
        self.params = params
        for name, values in internal_values(params).items():
            self._set_target(name, values)

    def set_gait(self, gait: GaitConfig) -> None:
        """New desired phase offsets (the coupling C stays); Φ follows with α_phaseDifference."""
        self.gait = gait
        current = self._rows("phase_offset")[0].tolist()
        wanted = [TWO_PI * offset for offset in gait.phase_offsets]
        self._set_target(
            "phase_offset",
            [current[leg] + math.remainder(wanted[leg] - current[leg], TWO_PI) for leg in range(4)],
        )

    # -- rollout -------------------------------------------------------------------------------

    def reset(self, seed: int = 0, initial_phases: Sequence[float] | None = None) -> None:
        """Start a rollout from standing still (as the reference controller's ``reset``)."""
        initial = internal_values(self.params, self.control.initial)
        for name in SMOOTHED_NAMES:
            value, target = self._rows(name)
            value[:] = [float(v) for v in initial.get(name, target.tolist())]
            self._move(name)
        legs, flags = self.legs, self.flags
        k.apply_all(legs, self.links, self.constants)
        if initial_phases is None:
            initial_phases = np.random.default_rng(seed).uniform(0.0, TWO_PI, 4)
        if len(initial_phases) != 4:
            raise ValueError(
                f"initial_phases must hold 4 phases (FL, FR, HL, HR), got {initial_phases!r}"
            )
        legs[k.PHASE] = [float(phase) % TWO_PI for phase in initial_phases]
        legs[k.VELOCITY] = 0.0
        for leg in range(4):
            k.new_cycle(legs, flags, leg)
        flags[k.CONTACT] = False
        self.counts[k.TICKS] = 0
        self.command.hip_enabled[:] = True
        k.trajectories(legs, flags, self.command.hip_enabled)
        legs[k.HIP_PREVIOUS] = legs[k.HIP_DES]
        legs[k.KNEE_PREVIOUS] = legs[k.KNEE_DES]
        legs[k.HIP_INTEGRAL] = 0.0
        legs[k.KNEE_INTEGRAL] = 0.0
        self.command.hip_current[:] = 0.0
        self.command.knee_current[:] = 0.0

    def __call__(self, obs: Observation) -> Command:
        """One control period in one compiled call; returns :attr:`command`."""
        command = self.command
        k.tick(self.legs, self.flags, self.counts, self.constants, self.links, obs.contact,
               obs.hip_angle, obs.hip_velocity, obs.knee_angle, obs.knee_velocity,
               command.hip_current, command.knee_current, command.hip_enabled)
        return command
