"""Shared figure plumbing: a headless pyplot, saving one figure as PNG and PDF, and the
:class:`Plotted` record each plotting function returns (files written, arrays drawn).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from morti_lab import registry
from morti_lab.extras import require

FORMATS = ("png", "pdf")
LEG_COLORS = {"FL": "tab:blue", "FR": "tab:orange", "HL": "tab:green", "HR": "tab:red"}
"""One colour per leg, as in the paper's Fig. 4b (front left blue, front right orange)."""
UNKNOWN_REFLEX_COLOR = "grey"
"""The colour of a reflex without one (or recorded by a plugin that is not installed now)."""


def reflex_color(name: str) -> str:
    """The colour of reflex ``name`` in figures: its class's ``color`` (the built-ins those of
    Fig. 2d / 4b: late touchdown red, early touchdown purple, early toe-off green, late toe-off
    yellow), :data:`UNKNOWN_REFLEX_COLOR` when it has none."""
    if name not in registry.names("reflex"):
        return UNKNOWN_REFLEX_COLOR
    return getattr(registry.get("reflex", name).factory, "color", "") or UNKNOWN_REFLEX_COLOR


@dataclass
class Plotted:
    """What a plotting function produced: the files and the data series behind them."""

    paths: list[Path]
    series: dict[str, Any] = field(default_factory=dict)


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend (safe without a display)."""
    matplotlib = require("matplotlib", "a figure")
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, out_dir: Path, stem: str, dpi: int = 150) -> list[Path]:
    """Write ``fig`` as ``<stem>.png`` and ``<stem>.pdf`` into ``out_dir`` and close it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in FORMATS:
        path = out_dir / f"{stem}.{fmt}"
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
        paths.append(path)
    pyplot().close(fig)
    return paths
