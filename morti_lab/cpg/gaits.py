"""Gaits as data (Table S4): per-leg phase offsets from which every Φ is derived.

A gait YAML in ``conf/gait/`` gives ``phase_offsets`` ψ in cycles for FL, FR, HL, HR; the
desired phase differences are Φ_jk = ψ_k − ψ_j (wrapped to (−π, π]), so Φ_jk = −Φ_kj always
holds. This corrects Table S4's typos (Φ_pace's last row and Φ_walk are not antisymmetric).
Importing this module registers every gait YAML shipped in the package's ``conf/gait/`` as a
``gait`` plugin; a gait config node works without registration (``gait.phase_offsets=[...]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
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


def register_gait_files() -> None:
    """Register every ``conf/gait/*.yaml`` of the package as a ``gait`` plugin."""
    for path in sorted(files("morti_lab.conf").joinpath("gait").iterdir(), key=lambda p: p.name):
        if not path.name.endswith(".yaml"):
            continue
        gait = build(GaitConfig, load_yaml(path), f"gait ({path.name})")
        registry.register(
            "gait",
            gait.name,
            BuiltinGait(gait),
            schema=GaitConfig,
            origin=__name__,
            description=_comment(path.read_text()),
        )


def _comment(text: str) -> str:
    """The first comment line of a YAML file, without its ``#``."""
    for line in text.splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""


register_gait_files()
