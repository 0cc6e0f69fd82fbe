"""Smooth parameter transitions (S13): ṗ_m = α_m·(p_m,des − p_m) for per-leg parameters.

Each named parameter is a list of four floats (FL, FR, HL, HR) moving towards its target with
rate α_m (1/s), integrated exactly per control period: p += (1 − e^(−α·dt))·(p_des − p), so a
step change reaches 95 % after ln 20/α ≈ 3/α seconds. A parameter snaps to its target once it is
within ``tolerance`` (after a number of ticks known from the start) and then costs nothing.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence


class Smoother:
    """First-order lags (S13) for named per-leg parameters, advanced by :meth:`step`."""

    def __init__(
        self,
        rates: Mapping[str, float],
        dt: float,
        tolerance: float = 1e-6,
        paired: Collection[str] = (),
    ) -> None:
        """``paired`` names hold one value per leg pair (FL = FR, HL = HR), like CpgParams."""
        self.value: dict[str, list[float]] = {name: [0.0] * 4 for name in rates}
        """Current p_m per name: four floats, updated in place."""
        self.target: dict[str, list[float]] = {name: [0.0] * 4 for name in rates}
        """Desired p_m,des per name."""
        self.gain = {name: 1.0 - math.exp(-rate * dt) for name, rate in rates.items()}
        self.tolerance = tolerance
        self.changed: list[str] = []
        """Names that moved during the last :meth:`step`."""
        self.paired = frozenset(paired)
        self._moving: list[list] = []  # [name, value, target, gain, ticks left, paired]

    def set_target(self, name: str, values: Sequence[float]) -> None:
        """Move ``name`` towards ``values`` from where it is now."""
        self.target[name][:] = [float(v) for v in values]
        self._move(name)

    def jump(self, name: str, values: Sequence[float]) -> None:
        """Set ``name`` to ``values`` at once (no transition)."""
        self.value[name][:] = [float(v) for v in values]
        self._move(name)

    def _move(self, name: str) -> None:
        if name in self.paired:
            for values in (self.value[name], self.target[name]):
                if values[0] != values[1] or values[2] != values[3]:
                    raise ValueError(f"{name} is paired: FL must equal FR and HL HR, got {values}")
        self._start(name)

    def _start(self, name: str) -> None:
        """(Re)start the transition of ``name``: the error shrinks by (1 − gain) per tick, so it
        is within ``tolerance`` after ln(tolerance/|error|)/ln(1 − gain) ticks."""
        value, target, gain = self.value[name], self.target[name], self.gain[name]
        ticks = transition_ticks(value, target, gain, self.tolerance)
        self._moving = [entry for entry in self._moving if entry[0] != name]
        self._moving.append([name, value, target, gain, ticks, name in self.paired])

    @property
    def settled(self) -> bool:
        """Whether every parameter sits at its target."""
        return not self._moving

    def step(self) -> list[str]:
        """Advance every moving parameter by one period; returns :attr:`changed`."""
        changed = self.changed
        changed.clear()
        moving = self._moving
        index = len(moving)
        while index:
            index -= 1
            entry = moving[index]
            value, target, gain = entry[1], entry[2], entry[3]
            if entry[5]:
                value[0] = value[1] = value[0] + gain * (target[0] - value[0])
                value[2] = value[3] = value[2] + gain * (target[2] - value[2])
            else:
                value[0] += gain * (target[0] - value[0])
                value[1] += gain * (target[1] - value[1])
                value[2] += gain * (target[2] - value[2])
                value[3] += gain * (target[3] - value[3])
            entry[4] -= 1
            if entry[4] <= 0:
                value[:] = target
                del moving[index]
            changed.append(entry[0])
        return changed


def transition_ticks(value: Sequence[float], target: Sequence[float], gain: float,
                     tolerance: float) -> int:
    """Ticks until the largest error between ``value`` and ``target`` is within ``tolerance``
    when it shrinks by (1 − ``gain``) per tick (0 when it is already)."""
    error = max(abs(float(t) - float(v)) for t, v in zip(target, value, strict=True))
    if error <= tolerance:
        return 0
    return 1 + math.ceil(math.log(tolerance / error) / math.log(1.0 - gain))
