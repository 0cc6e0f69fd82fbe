"""Early toe-off r_ETO (S3 D): stance contact lost in the second half of stance, before the
desired toe-off.

Active while the foot is off the ground at ``earliest`` ≤ ϕ < min(π, φ_kneeShift) − margin after
it had contact in this cycle. ``earliest`` (default π/2, the leg below the hip, S5) keeps a
touchdown bounce or a contact lost early in stance from flexing the knee under the loaded leg: a
toe-off can only come early once the leg has swung back past the hip. On the first such loss of
a cycle the knee flexion onset is re-timed from that moment with S7: φ_kneeShift' = ϕ_e +
max(δ_φ,knee, 0)·(2π − ϕ_e), no earlier than the desired touchdown's end and no later than the
nominal onset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from morti_lab import registry
from morti_lab.config import check_range, defaults_from
from morti_lab.reflexes.base import TWO_PI, LegState, Reflex


@dataclass(frozen=True)
@defaults_from("reflexes/eto.yaml", "eto")
class EarlyToeOffOptions:
    retime_knee: bool  # start the knee flexion early, from the time of the early toe-off
    margin: float  # rad before the desired toe-off in which a lift-off is on time
    earliest: float  # rad of warped stance phase before which a lift-off is ignored

    def __post_init__(self) -> None:
        check_range(self, "margin", 0.0, math.pi / 2)
        check_range(self, "earliest", 0.0, math.pi)


class EarlyToeOff(Reflex):
    """Early knee flexion when a stance foot loses contact after mid-stance (S3 D)."""

    name = "eto"
    color = "tab:green"  # early toe-off green (Fig. 2d / 4b)
    kernel = "early_toe_off"

    def __init__(self, options: EarlyToeOffOptions) -> None:
        super().__init__()
        self.options = options
        self._retime = options.retime_knee
        self._margin = options.margin
        self._earliest = options.earliest
        self._down = [False] * 4
        self._retimed = [False] * 4

    def kernel_constants(self) -> tuple[float, ...]:
        """The kernel's ETO_RETIME, ETO_MARGIN, ETO_EARLIEST."""
        return float(self._retime), self._margin, self._earliest

    def new_cycle(self, leg: int) -> None:
        self._down[leg] = False
        self._retimed[leg] = False
        super().new_cycle(leg)

    def update(self, legs: LegState) -> None:
        phase, contact, down, on = legs.phase, legs.contact, self._down, self._on
        end, margin, earliest = legs.toe_off_start, self._margin, self._earliest
        for leg in range(4):
            if phase[leg] < end[leg] - margin:
                if contact[leg]:
                    down[leg] = True
                elif down[leg] and phase[leg] >= earliest:
                    if not on[leg]:
                        self._set(leg, True)
                        if self._retime and not self._retimed[leg]:
                            self._retimed[leg] = True
                            legs.knee_onset[leg] = self._onset(legs, leg)
                    continue
            if on[leg]:
                self._set(leg, False)

    @staticmethod
    def _onset(legs: LegState, leg: int) -> float:
        """S7 from the early toe-off at ϕ_e, clipped to [max(ϕ_e, touchdown_end), nominal]."""
        lift = legs.phase[leg]
        onset = lift + max(legs.knee_phase_shift[leg], 0.0) * (TWO_PI - lift)
        return min(max(onset, lift, legs.touchdown_end[leg]), legs.toe_off_end[leg])


registry.register("reflex", "eto", EarlyToeOff, schema=EarlyToeOffOptions)
