"""``task=pendulum``: the toy example of S5 / Fig. S2. A PD-driven point-mass pendulum tracks
α_des = α_0·sin(2πft) for a sweep of frequencies f (all integrated at once, vectorised over f);
the mean |power| |τ·α̇| is lowest where f matches the natural frequency f_n = (1/2π)·sqrt(g/l).

Writes ``pendulum.csv`` (frequency_hz, mean_abs_power_w), ``pendulum.json`` (natural and
minimum-power frequency) and ``figS2_pendulum.png/.pdf`` into the run directory.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from morti_lab import registry
from morti_lab.config import RangeError, check_range, defaults_from

GRAVITY = 9.81


@dataclass(frozen=True)
@defaults_from("task/pendulum.yaml")
class PendulumOptions:
    mass: float  # m, kg: the point mass at the end of the rod
    length: float  # l, m: rod length
    amplitude: float  # α_0, deg: amplitude of the commanded oscillation
    kp: float  # k_p, N m/rad: PD stiffness gain
    kd: float  # k_d, N m s/rad: PD damping gain
    f_min: float  # Hz: lowest commanded frequency of the sweep
    f_max: float  # Hz: highest commanded frequency of the sweep
    n_frequencies: int  # number of frequencies, evenly spaced from f_min to f_max
    duration_s: float  # simulated seconds per frequency
    settle_s: float  # seconds discarded as the transient before power is averaged
    dt: float  # s: RK4 integration step

    def __post_init__(self) -> None:
        for name in ("mass", "length", "f_min", "dt", "duration_s"):
            check_range(self, name, 1e-9)
        check_range(self, "amplitude", 0.0, 90.0)
        check_range(self, "kp", 0.0)
        check_range(self, "kd", 0.0)
        check_range(self, "n_frequencies", 2)
        check_range(self, "settle_s", 0.0)
        if self.f_max <= self.f_min:
            raise RangeError("f_max", self.f_max, f"must exceed f_min={self.f_min:g}")
        if self.duration_s - self.settle_s < 1.0 / self.f_min:
            raise RangeError("settle_s", self.settle_s,
                             f"must leave at least one period of f_min ({1.0 / self.f_min:g} s) "
                             f"before duration_s={self.duration_s:g}")
        if self.dt > 0.05 / self.f_max:
            raise RangeError("dt", self.dt, f"must be at most {0.05 / self.f_max:g} s "
                             "(20 steps per period of f_max)")


def natural_frequency(options: PendulumOptions) -> float:
    """f_n = (1/2π)·sqrt(g/l) (S25) of the small-amplitude pendulum, Hz."""
    return math.sqrt(GRAVITY / options.length) / (2.0 * math.pi)


def sweep(options: PendulumOptions) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) and the mean |τ·α̇| (W) at each, over whole periods after ``settle_s``.

    The pendulum hangs down: α̈ = −(g/l)·sin α + τ/I with I = m·l²; the motor applies
    τ = k_p·(α_des − α) + k_d·(α̇_des − α̇) (S25 with its sign typos corrected).
    """
    frequency = np.linspace(options.f_min, options.f_max, options.n_frequencies)
    omega = 2.0 * math.pi * frequency
    amplitude = math.radians(options.amplitude)
    inertia = options.mass * options.length**2
    gravity_term = GRAVITY / options.length
    kp, kd, dt = options.kp / inertia, options.kd / inertia, options.dt
    half_turn = np.exp(0.5j * omega * dt)
    whole_periods = np.floor((options.duration_s - options.settle_s) * frequency)
    window_end = options.settle_s + whole_periods / frequency
    last_window_end = float(window_end.max())
    angle = np.zeros_like(frequency)
    rate = np.zeros_like(frequency)
    energy = np.zeros_like(frequency)
    phasor = amplitude * np.ones_like(half_turn)  # α_0·e^{iωt}: Im is α_des, ω·Re is α̇_des

    def acceleration(phasor: np.ndarray, angle: np.ndarray, rate: np.ndarray) -> np.ndarray:
        return (kp * (phasor.imag - angle) + kd * (omega * phasor.real - rate)
                - gravity_term * np.sin(angle))

    for step in range(int(round(options.duration_s / dt))):
        t = step * dt
        mid = phasor * half_turn
        a1 = acceleration(phasor, angle, rate)
        if options.settle_s <= t < last_window_end:
            torque = inertia * (a1 + gravity_term * np.sin(angle))
            inside = (t >= options.settle_s) & (t < window_end)
            energy += np.abs(torque * rate) * inside * dt
        a2 = acceleration(mid, angle + rate * dt / 2, rate + a1 * dt / 2)
        a3 = acceleration(mid, angle + (rate + a1 * dt / 2) * dt / 2, rate + a2 * dt / 2)
        phasor = mid * half_turn
        a4 = acceleration(phasor, angle + (rate + a2 * dt / 2) * dt, rate + a3 * dt)
        angle = angle + dt * (rate + dt * (a1 + a2 + a3) / 6)
        rate = rate + dt * (a1 + 2 * a2 + 2 * a3 + a4) / 6
    return frequency, energy / (window_end - options.settle_s)


@registry.register("task", "pendulum", schema=PendulumOptions)
def run_pendulum(spec: Any, cfg: Any, run_dir: Path) -> None:
    """Sweep the commanded frequency of the PD-driven pendulum (S5, Fig. S2)."""
    from morti_lab.plots.pendulum import power_sweep

    options: PendulumOptions = spec.task.options
    frequency, power = sweep(options)
    natural = natural_frequency(options)
    minimum = float(frequency[np.argmin(power)])
    run_dir.mkdir(parents=True, exist_ok=True)
    pd.DataFrame({"frequency_hz": frequency, "mean_abs_power_w": power}).to_csv(
        run_dir / "pendulum.csv", index=False, float_format="%.6g")
    facts = {"natural_frequency_hz": natural, "min_power_frequency_hz": minimum,
             "min_power_w": float(power.min()), "sweep_step_hz": float(frequency[1] - frequency[0])}
    (run_dir / "pendulum.json").write_text(json.dumps(facts, indent=2) + "\n")
    power_sweep(frequency, power, natural, run_dir)
    print(f"natural frequency {natural:.3f} Hz, minimum power {power.min():.3g} W "
          f"at {minimum:.3f} Hz")
