"""Time one controller tick (CPG + all four reflexes + both PID loops, four legs).

Prints the median µs per tick over ``--ticks`` ticks of synthetic observations (the lowest of
``--rounds`` rounds, since other work on the machine inflates some) for three regimes
of a rollout: parameters settled; the ramp from standing still (the first seconds after
``reset``, S13 moving amplitudes and frequency); and every parameter moving (a ``set_params``
changing all of them each second). Contacts follow the expected stance with random flips (2 % per
leg and tick), so every reflex fires now and then.
Run: ``python benchmarks/controller_tick.py``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from morti_lab import registry
from morti_lab.backends.base import Observation
from morti_lab.config import Section
from morti_lab.control import ControlConfig, Controller, MotorConstants
from morti_lab.cpg.params import CpgParams
from morti_lab.robots.morti import MortiOptions

MOTOR = MotorConstants.from_robot(MortiOptions())
"""Morti's motors and knee spring (conf/robot/morti.yaml)."""

ALTERNATE = (
    CpgParams(),
    CpgParams(
        hip_offset=2.0,
        hip_amplitude=12.0,
        knee_amplitude=25.0,
        knee_offset=7.0,
        frequency=1.2,
        knee_phase_shift=0.2,
        duty_factor_front=0.5,
        duty_factor_hind=0.6,
        overswing=0.05,
    ),
)


def build_controller() -> Controller:
    """The default controller with every registered reflex enabled, trotting."""
    reflexes = {
        name: Section(registry.get("reflex", name), registry.get("reflex", name).schema())
        for name in registry.names("reflex")
    }
    gait = registry.get("gait", "trot").factory()
    return Controller(CpgParams(), gait, reflexes, ControlConfig(), MOTOR)


def run(controller: Controller, ticks: int, regime: str, seed: int = 1) -> list[float]:
    """Seconds per tick in ``regime``: "settled", "ramp" or "moving"."""
    obs = Observation()
    flips = np.random.default_rng(seed).random((ticks, 4)) < 0.02
    clock = time.perf_counter
    durations = []
    controller.set_params(ALTERNATE[0])
    controller.reset(seed)
    if regime == "settled":
        for _ in range(int(30.0 / controller.dt)):
            np.less(controller.warped_phase, math.pi, out=obs.contact)
            controller(obs)
    for tick in range(ticks):
        if regime == "ramp" and tick % 2500 == 0:  # the first 5 s after a reset, again and again
            controller.reset(seed + tick)
        if regime == "moving" and tick % 500 == 0:
            controller.set_params(ALTERNATE[(tick // 500) % 2])
        np.not_equal(controller.warped_phase < math.pi, flips[tick], out=obs.contact)
        obs.hip_angle[:] = controller.hip_des
        obs.knee_angle[:] = controller.knee_des
        start = clock()
        controller(obs)
        durations.append(clock() - start)
    return durations


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20_000, help="timed ticks per regime, round")
    parser.add_argument("--rounds", type=int, default=3, help="rounds (the machine's load varies)")
    args = parser.parse_args()
    controller = build_controller()
    run(controller, 2_000, "moving")
    labels = {
        "settled": "parameters settled",
        "ramp": "ramp from standing still",
        "moving": "every parameter moving (S13)",
    }
    medians: dict[str, list[float]] = {regime: [] for regime in labels}
    for _ in range(args.rounds):
        for regime in labels:
            durations = np.array(run(controller, args.ticks, regime)) * 1e6
            medians[regime].append(statistics.median(durations))
    for regime, label in labels.items():
        rounds = ", ".join(f"{m:.1f}" for m in medians[regime])
        print(
            f"controller tick, {label}: median {min(medians[regime]):.1f} µs per tick "
            f"(best of {args.rounds} rounds of {args.ticks} ticks; rounds: {rounds})"
        )


if __name__ == "__main__":
    main()
