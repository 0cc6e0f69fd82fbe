"""Optional dependencies: the core (cpg, reflexes, control, costs, registry, config) needs numpy,
omegaconf and hydra-core only; simulators, optimiser libraries and plotting are extras of the
distribution. :func:`require` imports an optional module, or raises :class:`MissingExtraError`
whose one line names the extra to install.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from morti_lab.config import ConfigError

EXTRAS = {
    "mujoco": "mujoco",
    "pybullet": "pybullet",
    "skopt": "optim",
    "optuna": "optim",
    "cmaes": "optim",
    "matplotlib": "plots",
    "imageio": "plots",
    "imageio_ffmpeg": "plots",
    "ray": "ray",
    "numba": "compiled",
}
"""The top-level module -> the extra of ``morti-lab`` that installs it."""


def install_command(extra: str) -> str:
    """The one command that installs the extra ``extra`` of morti-lab."""
    return f'pip install "morti-lab[{extra}]"'


class MissingExtraError(ConfigError):
    """``<what> needs the extra [<extra>]: pip install "morti-lab[<extra>]"``: a
    :class:`ConfigError`, so the command ends with that one line (exit status 2)."""

    def __init__(self, needed_by: str, extra: str) -> None:
        self.key, self.value = needed_by, None
        self.allowed = f"needs the extra [{extra}]: {install_command(extra)}"
        self.needed_by, self.extra = needed_by, extra
        ValueError.__init__(self, f"{needed_by} {self.allowed}")


def require(module: str, needed_by: str) -> ModuleType:
    """``import module`` for ``needed_by`` (e.g. ``"backend=mujoco"``); a module that is not
    installed raises :class:`MissingExtraError`. An ImportError from inside an installed module
    (a broken install) is raised as it is."""
    top = module.split(".")[0]
    try:
        return importlib.import_module(module)
    except ImportError as error:
        if (error.name or "").split(".")[0] != top:
            raise
        raise MissingExtraError(needed_by, EXTRAS[top]) from error
