"""The reflex interface (supplement S3): a reflex reads the legs' warped phases and contacts,
reports its per-leg activity and may decelerate a phase, add knee flexion, switch a hip motor
off or re-time the knee flexion through the shared :class:`LegState`.

The controller calls :meth:`Reflex.update` once per tick (before the network integrates) and
:meth:`Reflex.new_cycle` for a leg whose phase wrapped past 2π (the nominal touchdown).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterable

import numpy as np

from morti_lab import registry

TWO_PI = 2.0 * math.pi


def reflex_names() -> tuple[str, ...]:
    """Every registered reflex, the built-ins first (late/early touchdown, early/late toe-off)
    then the others as they were registered: the order of a trace's reflex columns (which of
    them a run records: :func:`recorded_reflex_names`). Nothing is imported."""
    return tuple(registry.ordered_names("reflex"))


def recorded_reflex_names(enabled: Iterable[str] = ()) -> tuple[str, ...]:
    """The reflexes a run with the reflexes ``enabled`` records: its trace's
    ``reflex_<name>_<leg>`` columns, its result's ``reflex_activity`` and its campaign journal's
    ``reflex_<name>``. Every built-in reflex (:func:`morti_lab.registry.builtin`; 0 for one the
    run leaves off, so that ablations keep their columns) and every enabled one, in
    :func:`reflex_names` order (an enabled name the registry lacks last): installing a plugin
    never changes what a run that leaves its reflex off writes. Nothing is imported."""
    chosen = list(dict.fromkeys(enabled))
    ordered = reflex_names()
    recorded = [n for n in ordered if n in chosen or registry.builtin("reflex", n)]
    return (*recorded, *[n for n in chosen if n not in ordered])


def declared_kernel(reflex: Reflex) -> str:
    """The kernel that the class of ``reflex`` itself declares (empty if none: a subclass of a
    reflex with a kernel inherits none)."""
    return vars(type(reflex)).get("kernel", "")


class LegState:
    """What the reflexes see and command, as plain per-leg lists (FL, FR, HL, HR).

    Warped phases ϕ (S3): stance [0, π), swing [π, 2π). The desired touchdown lies between
    ``touchdown_start`` (late swing, 2π + min(δ_overSwing, 0)) and ``touchdown_end`` (early
    stance, max(δ_overSwing, 0)); the desired toe-off between ``toe_off_start`` =
    min(π, φ_kneeShift) and ``toe_off_end`` = max(π, φ_kneeShift) (the nominal toe-off π or the
    knee flexion onset).
    """

    def __init__(self) -> None:
        # Inputs, written by the controller (phase and contact every tick, the windows whenever
        # the parameters move).
        self.phase = [0.0] * 4  # ϕ, warped phase (rad)
        self.contact = [False] * 4  # measured foot contact
        self.touchdown_start = [TWO_PI] * 4  # rad: desired touchdown window opens (late swing)
        self.touchdown_end = [0.0] * 4  # rad: desired touchdown window closes (early stance)
        self.toe_off_start = [math.pi] * 4  # rad: desired toe-off opens, min(π, φ_kneeShift)
        self.toe_off_end = [math.pi] * 4  # rad: desired toe-off closes, max(π, φ_kneeShift)
        self.knee_phase_shift = [0.0] * 4  # δ_φ,knee (S7), fraction of the swing
        # Outputs, reset by the controller (phase_rate every tick, the others at each wrap).
        self.phase_rate = [1.0] * 4  # factor on φ̇ (S16-S17)
        self.knee_extra = [0.0] * 4  # rad of knee flexion added to Θ_knee,des
        self.hip_enabled = [True] * 4  # hip motor on
        self.knee_onset = [math.inf] * 4  # rad: re-timed knee flexion onset (inf: the nominal)


class Reflex(ABC):
    """A contact reflex: per-leg activity in :attr:`active` (bool array (4,), updated in place)."""

    name = ""
    color = ""
    """The reflex's colour in figures and videos (a matplotlib colour; empty: grey)."""
    kernel = ""
    """The compiled tick's kernel that does what :meth:`update` does: its function's name in
    :data:`morti_lab.control.kernels.REFLEX_KERNELS`, fed by :meth:`kernel_constants`. Empty:
    none, and a controller with this reflex runs the python engine. Only the class that sets it
    has a kernel (:func:`declared_kernel`): a subclass may update differently."""

    def __init__(self) -> None:
        self.active = np.zeros(4, dtype=bool)
        """Which legs the reflex acts on (or measures a mismatch of) this tick."""
        self._on = [False] * 4

    def reset(self) -> None:
        """Forget everything (start of a rollout)."""
        for leg in range(4):
            self._set(leg, False)
            self.new_cycle(leg)

    @abstractmethod
    def update(self, legs: LegState) -> None:
        """Read ``legs.phase`` and ``legs.contact``; set activity; write the outputs it owns."""

    def kernel_constants(self) -> tuple[float, ...]:
        """The constants of :attr:`kernel`, from the options, in the kernel's order."""
        return ()

    def new_cycle(self, leg: int) -> None:
        """Leg ``leg`` wrapped past 2π: its activity of the last cycle ends; subclasses also
        forget their memory of that cycle."""
        self._set(leg, False)

    def _set(self, leg: int, on: bool) -> None:
        """Record the activity of ``leg`` (the array is only written on a change)."""
        if self._on[leg] is not on:
            self._on[leg] = on
            self.active[leg] = on


class DeceleratingReflex(Reflex):
    """A reflex that may hold a leg's phase back with S17's deceleration: after b consecutive
    ticks of :meth:`_decelerate` the leg's phase velocity is scaled by δ_decay^b, until
    :meth:`_release` or the next phase wrap forgets the count."""

    def __init__(self, decay: float) -> None:
        super().__init__()
        self._decay = decay
        self._rate = [1.0] * 4
        """Per leg δ_decay^b of the current deceleration (1: none)."""

    def new_cycle(self, leg: int) -> None:
        self._rate[leg] = 1.0
        super().new_cycle(leg)

    def _decelerate(self, legs: LegState, leg: int) -> None:
        """One more tick of S17's phase deceleration: the rate becomes δ_decay^b and scales the
        leg's phase velocity (cut to 0 below 1e-12: no denormal arithmetic)."""
        rate = self._rate
        rate[leg] = rate[leg] * self._decay if rate[leg] > 1e-12 else 0.0
        legs.phase_rate[leg] *= rate[leg]

    def _release(self, leg: int) -> None:
        """The leg's activity ends: its deceleration starts from 1 next time."""
        self._set(leg, False)
        self._rate[leg] = 1.0
