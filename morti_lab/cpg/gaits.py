"""Gaits as data (Table S4): per-leg phase offsets from which every Φ is derived.

A gait YAML in ``conf/gait/`` gives ``phase_offsets`` ψ in cycles for FL, FR, HL, HR; the
desired phase differences are Φ_jk = ψ_k − ψ_j (wrapped to (−π, π]), so Φ_jk = −Φ_kj always
holds. This corrects Table S4's typos (Φ_pace's last row and Φ_walk are not antisymmetric).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from morti_lab.config import RangeError


@dataclass(frozen=True)
class GaitConfig:
    name: str  # the gait's name, as listed by ``morti-lab task=plugins``
    phase_offsets: tuple[float, float, float, float]  # ψ per leg (FL, FR, HL, HR) in cycles
    coupling: tuple[tuple[float, ...], ...] | None = None  # C (S26); null: all-to-all, ones off the diagonal

    def __post_init__(self) -> None:
        if len(self.phase_offsets) != 4:
            raise RangeError("phase_offsets", list(self.phase_offsets), "must list 4 values (FL, FR, HL, HR)")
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
