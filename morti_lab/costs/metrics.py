"""Rollout metrics that are reported but never part of the cost: distance, the normalised torque
of eq. 1 and the percentage of time each reflex is active, all over the evaluated window.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from morti_lab.costs.signals import row_durations, time_average
from morti_lab.costs.terms import body_position, distance_travelled, recorded_reflexes

if TYPE_CHECKING:
    from morti_lab.results.trace import Trace


def rollout_metrics(trace: Trace, *, entrainment_s: float, end_s: float | None = None
                    ) -> dict[str, Any]:
    """``distance_m`` (x moved inside the window), ``x_body_m`` (S19's body position at the
    window's end, from the rollout's start), ``normalized_torque`` and ``reflex_activity`` of
    [entrainment_s, end_s).

    ``end_s`` None means the end of the trace (pass a fall time to stop there).
    """
    window = trace.window(entrainment_s, end_s)
    return {
        "distance_m": distance_travelled(window),
        "x_body_m": body_position(window),
        "normalized_torque": normalized_torque(window),
        "reflex_activity": reflex_activity(window),
    }


def normalized_torque(window: Trace) -> float:
    """Eq. 1: τ_normal = Σ_legs (mean|τ_hip,n| + mean|τ_knee,n|) / v̄_body, in N·m·s/m.

    Torque magnitudes are averaged (a signed mean of an oscillating torque is ~0); v̄_body is
    the body x travelled from the first to the last row over
    the time between them. NaN when the body did not move forward.
    """
    t = np.asarray(window["t"], dtype=float)
    if len(t) < 2 or t[-1] <= t[0]:
        return math.nan
    velocity = distance_travelled(window) / float(t[-1] - t[0])
    if velocity <= 0.0:
        return math.nan
    durations = row_durations(t)
    hip = time_average(np.abs(window.legs("hip_torque")), durations)
    knee = time_average(np.abs(window.legs("knee_torque")), durations)
    return float(np.sum(hip + knee) / velocity)


def reflex_activity(window: Trace) -> dict[str, float]:
    """Percent of the window's time each recorded reflex is active, averaged over the legs.

    Over whole steps this is the percentage of the step cycle the paper reports (Results).
    """
    durations = row_durations(window["t"])
    return {
        name: 100.0 * float(np.mean(time_average(window.legs(f"reflex_{name}") > 0.5, durations)))
        for name in recorded_reflexes(window)
    }

