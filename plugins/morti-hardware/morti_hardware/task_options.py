"""The options of ``task=hardware_validation`` and ``task=sim2real`` (their config nodes),
light to import: registering the tasks loads nothing of the rollout machinery."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from morti_hardware.options import CONFIG_PACKAGE
from morti_lab.config import ConfigError, RangeError, check_range, defaults_from

VALIDATION_FILE = "validation.csv"
CAMPAIGN_JOURNAL = "rollouts.csv"
SIM2REAL_FILE = "sim2real.md"
SIM2REAL_FIGURE = "sim2real"


@dataclass(frozen=True)
@defaults_from("task/hardware_validation.yaml", package=CONFIG_PACKAGE)
class ValidationOptions:
    """The protocol's own keys; the settling on the belt before a window may start and the
    window itself are the run's ``rollout.entrainment_s`` and ``rollout.evaluation_s``.
    Defaults: ``morti_hardware/conf/task/hardware_validation.yaml``."""

    params_file: str | None  # a campaign's best_params.yaml: the optimum (None: params.*)
    sets: int  # parameter sets around the optimum
    variation: float  # each varied parameter within ± this share of its optimum
    air_s: float  # s, entrainment in the air before the robot is lowered
    lowering_wait_s: float  # s, how long the loop waits for the robot to be lowered
    run_s: float  # s, on the treadmill after lowering
    stable_tolerance: float  # stable: speeds of the two cycles before differ < this share
    write_trace: bool  # write trace.csv into each set's directory
    resume: str | None  # a validation directory to continue

    def __post_init__(self) -> None:
        check_range(self, "sets", 1, 1000)
        check_range(self, "variation", 0.0, 0.5)
        check_range(self, "air_s", 0.0, 600.0)
        check_range(self, "lowering_wait_s", 0.1, 3600.0)
        check_range(self, "run_s", 0.1, 3600.0)
        check_range(self, "stable_tolerance", 0.0, 10.0)
        from morti_hardware._core import check_params_file

        check_params_file(self)

    def check_run(self, run: dict[str, Any]) -> None:
        """On backend=hardware, with room on the belt for rollout.entrainment_s (the settling
        before a window may start) and rollout.evaluation_s (the window)."""
        name = (run.get("backend") or {}).get("name")
        if name != "hardware":
            raise ConfigError("backend", name, "task=hardware_validation runs on "
                              "backend=hardware (without the robot: backend.bus=emulated)")
        rollout = run.get("rollout") or {}
        needed = float(rollout.get("entrainment_s", 10.0)) + float(
            rollout.get("evaluation_s", 10.0))
        if needed > self.run_s:
            raise ConfigError("task.run_s", self.run_s,
                              f"must hold rollout.entrainment_s + rollout.evaluation_s "
                              f"({needed:g} s)")


@dataclass(frozen=True)
@defaults_from("task/sim2real.yaml", package=CONFIG_PACKAGE)
class Sim2RealOptions:
    """Both keys required (``???`` in ``morti_hardware/conf/task/sim2real.yaml``)."""

    sim: str  # a campaign's run directory (rollouts.csv: its optimum) or a validation's
    # (validation.csv: its sets' mean, e.g. the emulated ideal model's)
    real: str  # a validation's run directory (validation.csv): the hardware sets

    def __post_init__(self) -> None:
        sim = Path(self.sim)
        if not ((sim / CAMPAIGN_JOURNAL).is_file() or (sim / VALIDATION_FILE).is_file()):
            raise RangeError("sim", str(sim), f"must be a run directory with {CAMPAIGN_JOURNAL} "
                                              f"or {VALIDATION_FILE}")
        if not (Path(self.real) / VALIDATION_FILE).is_file():
            raise RangeError("real", self.real, f"must be a run directory with {VALIDATION_FILE}")
