"""PLACEHOLDER: cost-term registrations."""
from dataclasses import dataclass

from morti_lab import registry


@dataclass(frozen=True)
class _Weight:
    weight: float = 1.0


for _name in ("feedback", "distance", "periodicity", "contact", "pitch"):
    registry.register("cost_term", _name, lambda options: options, schema=_Weight)
