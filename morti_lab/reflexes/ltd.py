"""Late touchdown r_LTD (S3 A, S16-S17): a leg past its desired touchdown without contact waits.

After b consecutive ticks in stance (ϕ ≥ touchdown_end + margin) without contact since the
last wrap, the leg's phase velocity is scaled by δ_decay^b (u of S17), until contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from morti_lab import registry
from morti_lab.config import check_range, defaults_from
from morti_lab.reflexes.base import DeceleratingReflex, LegState


@dataclass(frozen=True)
@defaults_from("reflexes/ltd.yaml", "ltd")
class LateTouchdownOptions:
    decay: float  # δ_decay (S17): φ̇ is scaled by decay^b after b ticks without contact
    margin: float  # rad of warped phase past the desired touchdown before the leg waits

    def __post_init__(self) -> None:
        check_range(self, "decay", 0.0, 1.0)
        check_range(self, "margin", 0.0, math.pi / 2)


class LateTouchdown(DeceleratingReflex):
    """Phase deceleration while a leg waits for its touchdown (S16-S17)."""

    name = "ltd"
    color = "tab:red"  # late touchdown red (Fig. 2d / 4b)
    kernel = "late_touchdown"

    def __init__(self, options: LateTouchdownOptions) -> None:
        super().__init__(options.decay)
        self.options = options
        self._margin = options.margin
        self._touched = [False] * 4

    def kernel_constants(self) -> tuple[float, ...]:
        """The kernel's LTD_DECAY, LTD_MARGIN."""
        return self._decay, self._margin

    def new_cycle(self, leg: int) -> None:
        self._touched[leg] = False
        super().new_cycle(leg)

    def update(self, legs: LegState) -> None:
        phase, contact, start = legs.phase, legs.contact, legs.touchdown_end
        touched, on, margin = self._touched, self._on, self._margin
        decelerate = self._decelerate
        for leg in range(4):
            if contact[leg]:
                touched[leg] = True
            elif not touched[leg] and start[leg] + margin <= phase[leg] < math.pi:
                decelerate(legs, leg)
                if not on[leg]:
                    self._set(leg, True)
                continue
            if on[leg]:
                self._release(leg)


registry.register("reflex", "ltd", LateTouchdown, schema=LateTouchdownOptions)
