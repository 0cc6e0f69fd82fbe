"""The composed run config and emulated hardware backends built from it (the tests' common
set-up; not named conftest, which the core's tests import by that name)."""

from __future__ import annotations

from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from morti_lab import registry
from morti_lab.run_spec import validate_run

EMULATED = ["backend=hardware", "backend.bus=emulated"]


def plain_config(*overrides: str) -> dict:
    """The composed run config (plain containers, without ``hydra``) for ``overrides``."""
    registry.load_plugins()
    GlobalHydra.instance().clear()
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", list(overrides))
    GlobalHydra.instance().clear()
    return {k: v for k, v in OmegaConf.to_container(cfg, resolve=True).items() if k != "hydra"}


def make_backend(*overrides: str, seed: int = 0):
    """An emulated hardware backend of ``backend.*`` overrides (after ``backend=hardware``)."""
    spec = validate_run(plain_config(*EMULATED, *overrides))
    return spec.backend.create(spec.robot.create(), seed)
