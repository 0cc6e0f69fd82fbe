"""Early touchdown r_ETD (S3 C): contact during swing, after the foot had lifted and before the
desired touchdown window, flexes the knee by another 5° and switches the hip motor off until
the next phase wrap (2π).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from morti_lab import registry
from morti_lab.config import check_range
from morti_lab.reflexes.base import LegState, Reflex


@dataclass(frozen=True)
class EarlyTouchdownOptions:
    extra_knee_flexion: float = 5.0  # deg of knee flexion added until the next phase wrap
    disable_hip: bool = True  # switch the leg's hip motor off until the next phase wrap
    margin: float = 0.0  # rad before the desired touchdown window in which contact is on time

    def __post_init__(self) -> None:
        check_range(self, "extra_knee_flexion", 0.0, 30.0)
        check_range(self, "margin", 0.0, math.pi / 2)


class EarlyTouchdown(Reflex):
    """Knee pull-up and hip switch-off on a premature touchdown (S3 C)."""

    name = "etd"

    def __init__(self, options: EarlyTouchdownOptions) -> None:
        super().__init__()
        self.options = options
        self._extra = math.radians(options.extra_knee_flexion)
        self._disable_hip = options.disable_hip
        self._margin = options.margin
        self._lifted = [False] * 4

    def new_cycle(self, leg: int) -> None:
        self._lifted[leg] = False
        super().new_cycle(leg)

    def update(self, legs: LegState) -> None:
        phase, contact, end, lifted, on = (
            legs.phase,
            legs.contact,
            legs.touchdown_start,
            self._lifted,
            self._on,
        )
        margin = self._margin
        for leg in range(4):
            if on[leg] or not math.pi <= phase[leg] < end[leg] - margin:
                continue
            if not contact[leg]:
                lifted[leg] = True
            elif lifted[leg]:
                self._set(leg, True)
                legs.knee_extra[leg] = self._extra
                if self._disable_hip:
                    legs.hip_enabled[leg] = False


registry.register("reflex", "etd", EarlyTouchdown, schema=EarlyTouchdownOptions)
