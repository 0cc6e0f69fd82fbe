"""The ``morti_lab.plugins`` entry point: registers ``backend=hardware`` and the tasks
``hardware_validation`` and ``sim2real``, each with its config node in Hydra's ConfigStore (so
``backend=hardware`` is a choice of the ``backend`` group) read from its YAML file in
``morti_hardware/conf/``. Nothing heavy is imported here."""

from __future__ import annotations

from importlib.resources import files
from typing import Any

from hydra.core.config_store import ConfigStore

from morti_hardware.options import CONFIG_PACKAGE
from morti_lab import registry
from morti_lab.config import read_yaml


def _node(path: str) -> dict[str, Any]:
    """The config node ``path`` of ``morti_hardware/conf/`` (shipped in the wheel): ``name`` and
    every default, the file the schema's ``@defaults_from`` reads, stored as it is."""
    return read_yaml((files(CONFIG_PACKAGE) / path).read_text(encoding="utf-8"))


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
    store.store(group="backend", name="hardware", node=_node("backend/hardware.yaml"),
                provider=__name__)
    registry.register("task", "hardware_validation", run_validation, schema=ValidationOptions,
                      origin=__name__, journal=VALIDATION_FILE)
    store.store(group="task", name="hardware_validation",
                node=_node("task/hardware_validation.yaml"), provider=__name__)
    registry.register("task", "sim2real", run_sim2real, schema=Sim2RealOptions, origin=__name__)
    store.store(group="task", name="sim2real", node=_node("task/sim2real.yaml"),
                provider=__name__)
