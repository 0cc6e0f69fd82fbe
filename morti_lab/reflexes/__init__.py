"""PLACEHOLDER: reflex registrations."""
from dataclasses import dataclass

from morti_lab import registry


@dataclass(frozen=True)
class _Empty:
    pass


for _name in ("ltd", "etd", "eto", "lto"):
    registry.register("reflex", _name, lambda options: options, schema=_Empty)
