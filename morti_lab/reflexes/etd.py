"""Early touchdown r_ETD (S3 C): contact while the swing leg swings forward and its knee extends,
after the foot had lifted off and before the desired touchdown window, flexes the knee by another
5° and switches the hip motor off until the next phase wrap (2π).

The window opens ``window_start`` of the way through the knee window, from the flexion onset
φ_kneeShift = π(1 + δ_φ,knee) to the shifted touchdown 2π + δ_overSwing (0.5: where the knee
turns from flexion to extension), and never before the toe-off π. A lift-off is the loss of a
contact seen in the same cycle, so a foot that was still in the air at the start does not count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from morti_lab import registry
from morti_lab.config import check_range, defaults_from
from morti_lab.reflexes.base import LegState, Reflex


@dataclass(frozen=True)
@defaults_from("reflexes/etd.yaml", "etd")
class EarlyTouchdownOptions:
    extra_knee_flexion: float  # deg of knee flexion added until the next phase wrap
    disable_hip: bool  # switch the leg's hip motor off until the next phase wrap
    margin: float  # rad before the desired touchdown window in which contact is on time
    window_start: float  # share of the knee window before which swing contact is ignored

    def __post_init__(self) -> None:
        check_range(self, "extra_knee_flexion", 0.0, 30.0)
        check_range(self, "margin", 0.0, math.pi / 2)
        check_range(self, "window_start", 0.0, 1.0)


class EarlyTouchdown(Reflex):
    """Knee pull-up and hip switch-off on a premature touchdown (S3 C)."""

    name = "etd"
    color = "tab:purple"  # early touchdown purple (Fig. 2d / 4b)
    kernel = "early_touchdown"

    def __init__(self, options: EarlyTouchdownOptions) -> None:
        super().__init__()
        self.options = options
        self._extra = math.radians(options.extra_knee_flexion)
        self._disable_hip = options.disable_hip
        self._margin = options.margin
        self._share = options.window_start
        self._down = [False] * 4
        self._lifted = [False] * 4

    def kernel_constants(self) -> tuple[float, ...]:
        """The kernel's ETD_EXTRA (rad), ETD_DISABLE_HIP, ETD_MARGIN, ETD_SHARE."""
        return self._extra, float(self._disable_hip), self._margin, self._share

    def new_cycle(self, leg: int) -> None:
        self._down[leg] = False
        self._lifted[leg] = False
        super().new_cycle(leg)

    def update(self, legs: LegState) -> None:
        phase, contact, start, end = (
            legs.phase,
            legs.contact,
            legs.touchdown_start,
            legs.touchdown_end,
        )
        down, lifted, on, share = self._down, self._lifted, self._on, self._share
        margin, pi = self._margin, math.pi
        for leg in range(4):
            if on[leg]:
                continue
            if contact[leg]:
                if not lifted[leg]:
                    down[leg] = True
                    continue
            elif phase[leg] >= pi:
                lifted[leg] = down[leg]
                continue
            else:
                continue
            # Contact after a lift-off: early if the knee already extends (S3 C).
            onset = pi * (1.0 + legs.knee_phase_shift[leg])
            touchdown = start[leg] + end[leg]  # 2π + δ_overSwing
            opens = onset + share * (touchdown - onset)
            if (opens if opens > pi else pi) <= phase[leg] < start[leg] - margin:
                self._set(leg, True)
                legs.knee_extra[leg] = self._extra
                if self._disable_hip:
                    legs.hip_enabled[leg] = False


registry.register("reflex", "etd", EarlyTouchdown, schema=EarlyTouchdownOptions)
