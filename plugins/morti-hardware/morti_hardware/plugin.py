"""The ``morti_lab.plugins`` entry point: registers ``backend=hardware`` and the tasks
``hardware_validation`` and ``sim2real``, each with its config node in Hydra's ConfigStore (so
``backend=hardware`` is a choice of the ``backend`` group). Nothing heavy is imported here."""

from __future__ import annotations

import dataclasses
from typing import Any

from hydra.core.config_store import ConfigStore

from morti_lab import registry


def _node(name: str, schema: type) -> dict[str, Any]:
    node: dict[str, Any] = {"name": name}
    for field in dataclasses.fields(schema):
        if field.default is not dataclasses.MISSING:
            value = field.default
        elif field.default_factory is not dataclasses.MISSING:
            value = field.default_factory()
        else:
            value = "???"
        node[field.name] = list(value) if isinstance(value, tuple) else value
    return node


def _make_hardware(options: Any, robot: Any, seed: int = 0) -> Any:
    """The real Morti over its buses (backend.bus=emulated: over MuJoCo-fed device emulators)."""
    from morti_hardware.backend import make_hardware

    return make_hardware(options, robot, seed)


def register() -> None:
    from morti_hardware.options import HardwareOptions
    from morti_hardware.tasks import (
        Sim2RealOptions,
        ValidationOptions,
        run_sim2real,
        run_validation,
    )

    store = ConfigStore.instance()
    registry.register("backend", "hardware", _make_hardware, schema=HardwareOptions,
                      origin=__name__, features=(), exclusive_realtime=True)
    store.store(group="backend", name="hardware", node=_node("hardware", HardwareOptions),
                provider=__name__)
    registry.register("task", "hardware_validation", run_validation, schema=ValidationOptions,
                      origin="morti_hardware.tasks", journal="validation.csv")
    store.store(group="task", name="hardware_validation",
                node=_node("hardware_validation", ValidationOptions), provider=__name__)
    registry.register("task", "sim2real", run_sim2real, schema=Sim2RealOptions,
                      origin="morti_hardware.tasks")
    store.store(group="task", name="sim2real", node=_node("sim2real", Sim2RealOptions),
                provider=__name__)
