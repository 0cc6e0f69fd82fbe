"""A third party's reflex for the tests, registered by :func:`register` the way a distribution's
entry point registers one (its origin outside morti_lab): ``foot_down`` is active on every leg
whose foot is down and acts on nothing."""

from __future__ import annotations

from dataclasses import dataclass

from morti_lab import registry
from morti_lab.reflexes.base import LegState, Reflex


@dataclass(frozen=True)
class FootDownOptions:
    pass


class FootDown(Reflex):
    """Measures (acts on nothing): the legs whose measured contact is on."""

    name = "foot_down"
    color = "tab:olive"

    def __init__(self, options: FootDownOptions) -> None:
        super().__init__()
        self.options = options

    def update(self, legs: LegState) -> None:
        for leg in range(4):
            self._set(leg, bool(legs.contact[leg]))


def register() -> None:
    """Register ``foot_down`` as a ``reflex`` plugin of this (third-party) module."""
    registry.register("reflex", FootDown.name, FootDown, schema=FootDownOptions, origin=__name__)
