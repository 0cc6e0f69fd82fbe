"""``task=robot``: what morti-lab made of the chosen robot (``robot=<name>``): its leg map
(the joints and feet found, ``robot.legs: auto`` included), signs and standing pose, masses and
sizes, printed and written to robot.json, so that a robot from a file can be checked before a
campaign. Nothing is simulated."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from morti_lab import registry

ROBOT_FILE = "robot.json"


@registry.register("task", "robot")
def run_robot(spec: Any, cfg: Any, run_dir: Path) -> dict[str, Any]:
    """Print the robot's description and write it to robot.json."""
    model = spec.robot.create()
    described = {"robot": spec.robot.name, **model.description()}
    print(_lines(described))
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / ROBOT_FILE).write_text(json.dumps(described, indent=2) + "\n", encoding="utf-8")
    return described


def _lines(value: Any, indent: int = 0) -> str:
    """A nested dict as indented ``key: value`` lines (short lists and leaf dicts on one)."""
    pad = "  " * indent
    rows = []
    for key, item in value.items():
        if isinstance(item, dict) and any(isinstance(v, dict) for v in item.values()):
            rows.append(f"{pad}{key}:")
            rows.append(_lines(item, indent + 1))
        elif isinstance(item, dict):
            inner = "  ".join(f"{k} {v}" for k, v in item.items())
            rows.append(f"{pad}{key}: {inner}")
        else:
            rows.append(f"{pad}{key}: {item}")
    return "\n".join(rows)
