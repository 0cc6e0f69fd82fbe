"""PLACEHOLDER: owned by the controller work; ControlConfig's fields are filled there."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ControlConfig:
    control_hz: float = 500.0  # CPG and control loop rate, Hz
