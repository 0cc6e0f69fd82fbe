"""Joint control (S14-S15) and the Controller that ties the CPG, the reflexes and the PID loops.

``Controller`` (the python engine) is imported when first asked for: the compiled engine
(:mod:`morti_lab.control.compiled`) lives below it and must not import it.
"""

from __future__ import annotations

from typing import Any

from morti_lab.control.config import ControlConfig
from morti_lab.control.motor import MotorConstants

__all__ = ["ControlConfig", "Controller", "MotorConstants"]


def __getattr__(name: str) -> Any:
    if name == "Controller":
        from morti_lab.control.controller import Controller

        return Controller
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
