"""Gaits as data (Table S4): per-leg phase offsets from which every Φ is derived.

A gait YAML in ``conf/gait/`` gives ``phase_offsets`` ψ in cycles for FL, FR, HL, HR; the
desired phase differences are Φ_jk = ψ_k − ψ_j (wrapped to (−π, π]), so Φ_jk = −Φ_kj always
holds. This corrects Table S4's typos (Φ_pace's last row and Φ_walk are not antisymmetric).
Importing this module registers every gait YAML shipped in the package's ``conf/gait/`` as a
``gait`` plugin. A gait is chosen one way: ``gait.name`` names a registered gait (the run's
``gait`` section may override its offsets). A third party registers its gait once
(:func:`register_gait`); :func:`store_config_nodes` gives every registered gait without a YAML file
its Hydra config node (group ``gait``), so ``gait=<name>`` composes.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from importlib.resources import files

import numpy as np

from morti_lab import registry
from morti_lab.config import RangeError, build, load_yaml


@dataclass(frozen=True)
class GaitConfig:
    name: str  # the gait's name, as listed by ``morti-lab task=plugins``
    phase_offsets: tuple[float, float, float, float]  # ψ per leg (FL, FR, HL, HR) in cycles
    coupling: tuple[tuple[float, ...], ...] | None = None  # C (S26); null: all-to-all

    def __post_init__(self) -> None:
        if len(self.phase_offsets) != 4:
            raise RangeError(
                "phase_offsets", list(self.phase_offsets), "must list 4 values (FL, FR, HL, HR)"
            )
        if self.coupling is not None and (
            len(self.coupling) != 4 or any(len(row) != 4 for row in self.coupling)
        ):
            raise RangeError("coupling", self.coupling, "must be a 4x4 matrix")

    def phase_differences(self) -> np.ndarray:
        """Φ (4x4, rad): Φ_jk = ψ_k − ψ_j wrapped to (−π, π]."""
        psi = 2.0 * math.pi * np.asarray(self.phase_offsets, dtype=float)
        diff = psi[None, :] - psi[:, None]
        return math.pi - np.mod(math.pi - diff, 2.0 * math.pi)

    def coupling_matrix(self) -> np.ndarray:
        """C (4x4): the configured one, or full bidirectional coupling (S26)."""
        if self.coupling is None:
            return np.ones((4, 4)) - np.eye(4)
        return np.asarray(self.coupling, dtype=float)


class BuiltinGait:
    """The factory of a registered gait: returns its :class:`GaitConfig`."""

    def __init__(self, gait: GaitConfig) -> None:
        self.gait = gait

    def __call__(self, options: GaitConfig | None = None) -> GaitConfig:
        return self.gait if options is None else options


def register_gait(gait: GaitConfig, *, description: str = "", origin: str | None = None) -> None:
    """Register ``gait`` as the ``gait`` plugin ``gait.name`` (its config node follows from
    :func:`store_config_nodes`)."""
    registry.register("gait", gait.name, BuiltinGait(gait), schema=GaitConfig,
                      origin=origin or __name__, description=description)


def store_config_nodes() -> None:
    """A Hydra ConfigStore node (group ``gait``) for every registered gait without a YAML file in
    ``conf/gait/``: the gait's own fields, so ``gait=<name>`` composes and validates like a
    shipped one. Called when the registry loads its plugins."""
    from hydra.core.config_store import ConfigStore

    shipped = {path.name.removesuffix(".yaml") for path in _gait_files()}
    store = ConfigStore.instance()
    for name in registry.names("gait"):
        if name not in shipped:
            found = registry.get("gait", name)
            node = {key: list(value) if isinstance(value, tuple) else value
                    for key, value in asdict(found.factory(None)).items()}
            store.store(group="gait", name=name, node=node, provider=found.origin)


def _gait_files() -> list:
    """The package's ``conf/gait/*.yaml`` files, by name."""
    folder = files("morti_lab.conf").joinpath("gait")
    return sorted((p for p in folder.iterdir() if p.name.endswith(".yaml")), key=lambda p: p.name)


def register_gait_files() -> None:
    """Register every ``conf/gait/*.yaml`` of the package as a ``gait`` plugin."""
    for path in _gait_files():
        gait = build(GaitConfig, load_yaml(path), f"gait ({path.name})")
        register_gait(gait, description=_comment(path.read_text()))


def _comment(text: str) -> str:
    """The first comment line of a YAML file, without its ``#``."""
    for line in text.splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""


register_gait_files()
