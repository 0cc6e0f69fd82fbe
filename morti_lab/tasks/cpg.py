"""``task=cpg``: the closed-loop CPG controller without physics.

Every tick the reflexes see the contact they expect (contact while the warped phase is in stance,
[0, π)) and the joints follow their targets exactly. Writes ``cpg_trace.csv`` (``t``,
``phase_<leg>`` in rad, ``hip_des_<leg>`` and ``knee_des_<leg>`` in deg, ``hip_current_<leg>`` and
``knee_current_<leg>`` in A, commanded through the motors of ``robot.*``, for FL, FR, HL, HR) into
the run directory and prints the final phase differences against Φ and the reflex activity.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from morti_lab import LEGS, registry
from morti_lab.backends.base import Observation
from morti_lab.config import RangeError, check_range, defaults_from
from morti_lab.control.controller import MotorConstants, make_controller
from morti_lab.rollout import run_ticks


@dataclass(frozen=True)
@defaults_from("task/cpg.yaml")
class CpgTaskOptions:
    duration: float  # simulated seconds
    initial_phases: tuple[float, ...] | None  # rad (FL, FR, HL, HR); null: from seed

    def __post_init__(self) -> None:
        check_range(self, "duration", 0.01, 3600.0)
        if self.initial_phases is not None and len(self.initial_phases) != 4:
            raise RangeError(
                "initial_phases", list(self.initial_phases), "must list 4 phases (FL, FR, HL, HR)"
            )


@dataclass
class CpgTrace:
    """The open-loop run: time (n,), per-leg phase, targets, commanded currents and reflex
    activity (n, 4)."""

    time: np.ndarray
    phase: np.ndarray
    hip_des: np.ndarray
    knee_des: np.ndarray
    hip_current: np.ndarray
    knee_current: np.ndarray
    reflex_active: dict[str, np.ndarray]

    def frame(self) -> pd.DataFrame:
        """The ``cpg_trace.csv`` columns: phases in rad, angles in deg, currents in A."""
        columns: dict[str, np.ndarray] = {"t": self.time}
        for index, leg in enumerate(LEGS):
            columns[f"phase_{leg}"] = self.phase[:, index]
        for index, leg in enumerate(LEGS):
            columns[f"hip_des_{leg}"] = np.degrees(self.hip_des[:, index])
        for index, leg in enumerate(LEGS):
            columns[f"knee_des_{leg}"] = np.degrees(self.knee_des[:, index])
        for index, leg in enumerate(LEGS):
            columns[f"hip_current_{leg}"] = self.hip_current[:, index]
        for index, leg in enumerate(LEGS):
            columns[f"knee_current_{leg}"] = self.knee_current[:, index]
        return pd.DataFrame(columns)


def run_open_loop(controller: Any, duration: float) -> CpgTrace:
    """Drive ``controller`` (already reset) for ``duration`` s with the contacts it expects,
    through the one control loop (:func:`morti_lab.rollout.run_ticks`)."""
    ticks = max(1, round(duration / controller.dt))
    obs = Observation()
    trace = CpgTrace(
        time=np.empty(ticks),
        phase=np.empty((ticks, 4)),
        hip_des=np.empty((ticks, 4)),
        knee_des=np.empty((ticks, 4)),
        hip_current=np.empty((ticks, 4)),
        knee_current=np.empty((ticks, 4)),
        reflex_active={name: np.empty((ticks, 4), dtype=bool) for name in controller.reflex_active},
    )
    tick = 0

    def expected(command: Any = None) -> Observation:
        """The observation of a plant that does what the CPG expects: contact while the warped
        phase is in stance, joints at their targets."""
        np.less(controller.warped_phase, math.pi, out=obs.contact)
        obs.hip_angle[:] = controller.hip_des
        obs.knee_angle[:] = controller.knee_des
        obs.time = controller.time
        return obs

    def record(obs: Observation, controller: Any) -> None:
        nonlocal tick
        trace.time[tick] = controller.time
        trace.phase[tick] = controller.phase
        trace.hip_des[tick] = controller.hip_des
        trace.knee_des[tick] = controller.knee_des
        trace.hip_current[tick] = controller.command.hip_current
        trace.knee_current[tick] = controller.command.knee_current
        for name, active in controller.reflex_active.items():
            trace.reflex_active[name][tick] = active
        tick += 1

    run_ticks(controller, expected, expected(), ticks, record)
    return trace


def phase_lock_error(phase: np.ndarray, phase_differences: np.ndarray) -> np.ndarray:
    """(4, 4) wrapped error of φ_k − φ_j against Φ_jk (rad, in (−π, π])."""
    actual = phase[None, :] - phase[:, None]
    return np.angle(np.exp(1j * (actual - phase_differences)))


def summary(trace: CpgTrace, phase_differences: np.ndarray, enabled: Iterable[str]) -> list[str]:
    """Lines for a person: final phase differences vs Φ and the share of ticks each reflex acted
    (the most active leg's)."""
    final = trace.phase[-1]
    actual = np.angle(np.exp(1j * (final[1:] - final[0])))
    error = phase_lock_error(final, phase_differences)
    differences = ", ".join(
        f"{leg} {a:+.3f} (Φ {phi:+.3f})"
        for leg, a, phi in zip(LEGS[1:], actual, phase_differences[0, 1:], strict=True)
    )
    activity = ", ".join(
        f"{name} {100.0 * active.mean(axis=0).max():.1f} %" if name in enabled else f"{name} off"
        for name, active in trace.reflex_active.items()
    )
    return [
        f"phase differences to FL at the end (rad): {differences}",
        f"largest phase-lock error: {np.abs(error).max():.2e} rad",
        f"reflex activity (most active leg): {activity}",
    ]


@registry.register("task", "cpg", schema=CpgTaskOptions)
def run_cpg(spec: Any, cfg: Any, run_dir: Path) -> None:
    """Run the CPG controller without physics and write cpg_trace.csv."""
    options: CpgTaskOptions = spec.task.options
    motor = MotorConstants.from_robot(spec.robot.options)
    controller = make_controller(spec.params, spec.gait, spec.reflexes, spec.control, motor)
    controller.reset(spec.seed, options.initial_phases)
    trace = run_open_loop(controller, options.duration)
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / "cpg_trace.csv"
    trace.frame().to_csv(path, index=False, float_format="%.6g")
    print(
        f"gait {spec.gait.name}, {options.duration:g} s at {spec.control.control_hz:g} Hz -> {path}"
    )
    for line in summary(trace, spec.gait.phase_differences(), spec.reflexes):
        print(line)
