"""``task=plugins``: print every registered plugin by kind and where it comes from."""

from __future__ import annotations

from importlib.metadata import packages_distributions
from pathlib import Path
from typing import Any

from morti_lab import registry


def plugin_table() -> list[tuple[str, str, str, str]]:
    """(kind, name, distribution, module) for every registered plugin."""
    distributions = packages_distributions()
    rows = []
    for plugin in registry.all_plugins():
        top = plugin.origin.split(".")[0]
        dist = ",".join(sorted(set(distributions.get(top, [top]))))
        rows.append((plugin.kind, plugin.name, dist, plugin.origin))
    return rows


@registry.register("task", "plugins")
def run_plugins(spec: Any, cfg: Any, run_dir: Path) -> None:
    """Print every registered plugin by kind and where it comes from."""
    rows = plugin_table()
    width = max(len(name) for _, name, _, _ in rows)
    for kind in registry.KINDS:
        print(f"{kind}:")
        for row_kind, name, dist, module in rows:
            if row_kind == kind:
                print(f"  {name:<{width}}  {dist}  ({module})")
