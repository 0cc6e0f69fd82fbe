"""Registers a gait, a cost term and a reflex with morti-lab, the way any third-party
distribution does.

:func:`register` is the ``morti_lab.plugins`` entry point: it adds the gait ``gallop`` (registered
once: morti-lab gives it the Hydra config node ``gait/gallop``, so ``gait=gallop`` composes), the
cost term ``effort`` and the reflex ``mismatch``. morti-lab calls it once per process, before it
composes a config.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.config import check_range, defaults_from
from morti_lab.cpg.gaits import GaitConfig, register_gait
from morti_lab.reflexes.base import LegState, Reflex

GALLOP = GaitConfig(name="gallop", phase_offsets=(0.0, 0.1, 0.6, 0.5))
"""Transverse gallop: front legs a tenth of a cycle apart, hind legs half a cycle later."""
GALLOP_DESCRIPTION = "Transverse gallop (third-party example): psi = 0, 0.1, 0.6, 0.5 cycles"
CONFIG_PACKAGE = "morti_example_plugin.conf"
"""The plugin's option files (``morti_example_plugin/conf/``, in the wheel): every default."""


@dataclass(frozen=True)
@defaults_from("cost/effort.yaml", "effort", package=CONFIG_PACKAGE)
class EffortOptions:
    weight: float  # w_effort: weight of the mean squared joint torque in the cost

    def __post_init__(self) -> None:
        check_range(self, "weight", 0.0)


def effort(options: EffortOptions, window: Any, *, frequency: float) -> float:
    """J_effort = mean over the window of Σ_joints τ² (N² m²), hip and knee of every leg."""
    torques = np.hstack([window.legs("hip_torque"), window.legs("knee_torque")])
    return float(np.mean(np.sum(torques**2, axis=1))) if len(torques) else 0.0


@dataclass(frozen=True)
@defaults_from("reflexes/mismatch.yaml", "mismatch", package=CONFIG_PACKAGE)
class MismatchOptions:
    margin: float  # rad around touchdown (0, 2π) and toe-off (π) where a mismatch is ignored

    def __post_init__(self) -> None:
        check_range(self, "margin", 0.0, math.pi / 2)


class ContactMismatch(Reflex):
    """Measures (acts on nothing): a leg whose measured contact is not the one its warped phase
    expects (contact in stance [0, π), none in swing), away from the phase switches."""

    name = "mismatch"
    color = "tab:cyan"  # in figures and videos

    def __init__(self, options: MismatchOptions) -> None:
        super().__init__()
        self.options = options
        self._margin = options.margin

    def update(self, legs: LegState) -> None:
        margin, pi = self._margin, math.pi
        for leg in range(4):
            phase = legs.phase[leg]
            settled = margin <= phase < pi - margin or pi + margin <= phase < 2.0 * pi - margin
            self._set(leg, settled and legs.contact[leg] != (phase < pi))


def register() -> None:
    """Register the gallop gait, the effort cost term and the mismatch reflex."""
    register_gait(GALLOP, description=GALLOP_DESCRIPTION, origin=__name__)
    registry.register("cost_term", "effort", effort, schema=EffortOptions, origin=__name__)
    registry.register("reflex", "mismatch", ContactMismatch, schema=MismatchOptions,
                      origin=__name__)
