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


def run_validation(spec: Any, cfg: Any, run_dir: Any) -> float:
    """The paper's hardware validation around an optimum (III-F): validation.csv, resumable."""
    from morti_hardware.tasks import run_validation as run

    return run(spec, cfg, run_dir)


def run_sim2real(spec: Any, cfg: Any, run_dir: Any) -> None:
    """A campaign's optimum (or a validation's mean) beside a validation's sets: sim2real.md and
    a Fig. 5-style figure."""
    from morti_hardware.tasks import run_sim2real as run

    run(spec, cfg, run_dir)


def register() -> None:
    """Register the backend and the two tasks, each with its config node."""
    from morti_hardware.options import HardwareOptions
    from morti_hardware.task_options import VALIDATION_FILE, Sim2RealOptions, ValidationOptions

    store = ConfigStore.instance()
    registry.register("backend", "hardware", _make_hardware, schema=HardwareOptions,
                      origin=__name__, features=(), exclusive_realtime=True)
    store.store(group="backend", name="hardware", node=_node("hardware", HardwareOptions),
                provider=__name__)
    registry.register("task", "hardware_validation", run_validation, schema=ValidationOptions,
                      origin=__name__, journal=VALIDATION_FILE)
    store.store(group="task", name="hardware_validation",
                node=_node("hardware_validation", ValidationOptions), provider=__name__)
    registry.register("task", "sim2real", run_sim2real, schema=Sim2RealOptions, origin=__name__)
    store.store(group="task", name="sim2real", node=_node("sim2real", Sim2RealOptions),
                provider=__name__)
