"""The safety layer between the controller's command and the motor drivers: current limits no
command can pass (with soft start), the watchdog's counters, the fall stop, the e-stop's signal
handling, and the log of every safety event.

Nothing here can be switched off by a command: the limits are the backend's, set at build time.
"""

from __future__ import annotations

import logging
import math
import signal
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

log = logging.getLogger("morti_hardware.safety")


@dataclass
class SafetyEvent:
    time_s: float  # rollout time (s since the reset's end; homing is before 0)
    kind: str  # fault, estop, fall_stop, armed, disarmed, homed, soft_start, clamped, ...
    detail: str

    def as_dict(self) -> dict[str, Any]:
        return {"time_s": round(self.time_s, 6), "kind": self.kind, "detail": self.detail}


class SafetyLog:
    """Every safety event of the rollout, in order, also sent to the run's log."""

    def __init__(self) -> None:
        self.events: list[SafetyEvent] = []

    def clear(self) -> None:
        self.events.clear()

    def add(self, time_s: float, kind: str, detail: str) -> None:
        self.events.append(SafetyEvent(time_s, kind, detail))
        level = logging.INFO if kind in ("armed", "disarmed", "homed", "soft_start") else \
            logging.WARNING
        log.log(level, "safety %s at %.4f s: %s", kind, time_s, detail)

    def as_dicts(self) -> list[dict[str, Any]]:
        return [event.as_dict() for event in self.events]


class CurrentLimits:
    """Per-motor current limits: hips within ±``hip_max``, knees within [0, ``knee_max``] (the
    cable only pulls); non-finite set-points become 0. ``scale`` (soft start) shrinks both."""

    def __init__(self, hip_max: float, knee_max: float) -> None:
        if not (hip_max > 0 and knee_max > 0):
            raise ValueError(f"current limits must be > 0 A (hip {hip_max}, knee {knee_max})")
        self.hip_max, self.knee_max = float(hip_max), float(knee_max)
        self.clamped = 0
        """Set-points changed by a limit since the last reset."""

    def apply(self, hip: np.ndarray, knee: np.ndarray, scale: float,
              hip_out: np.ndarray, knee_out: np.ndarray) -> None:
        scale = min(max(scale, 0.0), 1.0)
        hip_limit, knee_limit = self.hip_max * scale, self.knee_max * scale
        np.copyto(hip_out, hip)
        np.copyto(knee_out, knee)
        bad_hip, bad_knee = ~np.isfinite(hip_out), ~np.isfinite(knee_out)
        hip_out[bad_hip] = 0.0
        knee_out[bad_knee] = 0.0
        before = int(bad_hip.sum() + bad_knee.sum())
        over = int((np.abs(hip_out) > hip_limit).sum() + (knee_out > knee_limit).sum()
                   + (knee_out < 0.0).sum())
        np.clip(hip_out, -hip_limit, hip_limit, out=hip_out)
        np.clip(knee_out, 0.0, knee_limit, out=knee_out)
        self.clamped += before + over


def soft_start_scale(elapsed_s: float, ramp_s: float) -> float:
    """Share of the current limits allowed ``elapsed_s`` after arming (linear ramp)."""
    return 1.0 if ramp_s <= 0 else min(1.0, max(0.0, elapsed_s / ramp_s))


class LostFrames:
    """Consecutive lost frames per device; a device past ``allowed`` is a fault."""

    def __init__(self, devices: int, allowed: int) -> None:
        self.allowed = allowed
        self.count = np.zeros(devices, dtype=int)
        self.total = 0

    def reset(self) -> None:
        self.count[:] = 0
        self.total = 0

    def note(self, device: int, lost: bool) -> bool:
        """Record one frame; True when the device is now past its allowance."""
        if lost:
            self.count[device] += 1
            self.total += 1
            return bool(self.count[device] > self.allowed)
        self.count[device] = 0
        return False


def fall_reason(pitch_rad: float, rail_m: float, max_pitch_deg: float,
                rail_limit_m: float) -> str | None:
    """Why the fall stop trips (pitch beyond its limit, the rail at its end), or None."""
    pitch = math.degrees(pitch_rad)
    if abs(pitch) > max_pitch_deg:
        return f"pitch {pitch:.1f} deg beyond ±{max_pitch_deg:g} deg"
    if abs(rail_m) > rail_limit_m:
        return f"rail at {rail_m:+.3f} m, beyond its end ±{rail_limit_m:g} m"
    return None


class StopSignals:
    """While installed, SIGINT and SIGTERM only record an e-stop request (the loop acts on it
    at its next tick, between two bus transfers, never inside one)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, request: Callable[[str], None]) -> None:
        self._request = request
        self._previous: dict[int, Any] = {}

    def install(self) -> None:
        if self._previous or not _main_thread():
            return
        for number in self.SIGNALS:
            self._previous[number] = signal.signal(number, self._handle)

    def restore(self) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous.clear()

    def _handle(self, number: int, frame: Any) -> None:
        self._request(signal.Signals(number).name)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()
