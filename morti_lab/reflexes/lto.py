"""Late toe-off r_LTO (S3 B): contact that persists past the desired toe-off (max(π, φ_kneeShift))
without the foot having lifted in this swing is measured; the phase deceleration of S17 is an
option, off by default as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from morti_lab import registry
from morti_lab.config import check_range, defaults_from
from morti_lab.reflexes.base import DeceleratingReflex, LegState


@dataclass(frozen=True)
@defaults_from("reflexes/lto.yaml", "lto")
class LateToeOffOptions:
    decelerate: bool  # also slow the phase (S17) while the foot stays down; paper: off
    decay: float  # δ_decay of that deceleration: φ̇ scaled by decay^b after b ticks
    margin: float  # rad past the desired toe-off before lasting contact counts as late

    def __post_init__(self) -> None:
        check_range(self, "decay", 0.0, 1.0)
        check_range(self, "margin", 0.0, math.pi / 2)


class LateToeOff(DeceleratingReflex):
    """Measures (and optionally waits out) a stance that lasts past the desired toe-off."""

    name = "lto"
    color = "gold"  # late toe-off yellow (Fig. 2d / 4b)
    kernel = "late_toe_off"

    def __init__(self, options: LateToeOffOptions) -> None:
        super().__init__(options.decay)
        self.options = options
        self._slows = options.decelerate
        self._margin = options.margin
        self._lifted = [False] * 4

    def kernel_constants(self) -> tuple[float, ...]:
        """The kernel's LTO_DECELERATE, LTO_DECAY, LTO_MARGIN."""
        return float(self._slows), self._decay, self._margin

    def new_cycle(self, leg: int) -> None:
        self._lifted[leg] = False
        super().new_cycle(leg)

    def update(self, legs: LegState) -> None:
        phase, contact, toe_off = legs.phase, legs.contact, legs.toe_off_end
        lifted, on, margin = self._lifted, self._on, self._margin
        for leg in range(4):
            if phase[leg] >= math.pi:
                if not contact[leg]:
                    lifted[leg] = True
                elif not lifted[leg] and phase[leg] >= toe_off[leg] + margin:
                    if self._slows:
                        self._decelerate(legs, leg)
                    if not on[leg]:
                        self._set(leg, True)
                    continue
            if on[leg]:
                self._release(leg)


registry.register("reflex", "lto", LateToeOff, schema=LateToeOffOptions)
