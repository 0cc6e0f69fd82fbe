"""Registers a gait and a cost term with morti-lab, the way any third-party distribution does.

:func:`register` is the ``morti_lab.plugins`` entry point: it adds the gait ``gallop`` to the
registry and to Hydra's ConfigStore (group ``gait``, so ``gait=gallop`` composes) and the cost
term ``effort``. morti-lab calls it once per process, before it composes a config.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from hydra.core.config_store import ConfigStore

from morti_lab import registry
from morti_lab.config import check_range
from morti_lab.cpg.gaits import BuiltinGait, GaitConfig

GALLOP = GaitConfig(name="gallop", phase_offsets=(0.0, 0.1, 0.6, 0.5))
"""Transverse gallop: front legs a tenth of a cycle apart, hind legs half a cycle later."""
GALLOP_DESCRIPTION = "Transverse gallop (third-party example): psi = 0, 0.1, 0.6, 0.5 cycles"


@dataclass(frozen=True)
class EffortOptions:
    weight: float = 0.01  # w_effort: weight of the mean squared joint torque in the cost

    def __post_init__(self) -> None:
        check_range(self, "weight", 0.0)


def effort(options: EffortOptions, window: Any, *, frequency: float) -> float:
    """J_effort = mean over the window of Σ_joints τ² (N² m²), hip and knee of every leg."""
    torques = np.hstack([window.legs("hip_torque"), window.legs("knee_torque")])
    return float(np.mean(np.sum(torques**2, axis=1))) if len(torques) else 0.0


def register() -> None:
    """Register the gallop gait (registry and ConfigStore) and the effort cost term."""
    registry.register(
        "gait", GALLOP.name, BuiltinGait(GALLOP), schema=GaitConfig,
        origin=__name__, description=GALLOP_DESCRIPTION,
    )
    node = {key: list(value) if isinstance(value, tuple) else value
            for key, value in asdict(GALLOP).items()}
    ConfigStore.instance().store(group="gait", name=GALLOP.name, node=node, provider=__name__)
    registry.register("cost_term", "effort", effort, schema=EffortOptions, origin=__name__)
