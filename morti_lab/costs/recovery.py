"""How a rollout coped with its perturbations, from the recorded trace (never in the cost).

Episodes are the runs of rows where a ``perturbation_<name>`` column is non-zero (runs less
than :data:`MERGE_GAP_S` apart are one episode). For each episode onset: the time until the
CPG phase error and the footfall-pattern error are back under :data:`TOLERANCE_CYCLES` for good
(until the next onset or the end of the trace, with at least :data:`HOLD_S` locked at the end):
the phases against the gait's pattern, the footfalls against the pattern the rollout kept in the
:data:`REFERENCE_S` before the first onset (a robot without reflexes keeps its own, off the
gait's),
and each reflex's activity in the :data:`REFLEX_WINDOW_S` after the onset.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from morti_lab import LEGS
from morti_lab.costs.signals import row_durations, time_average
from morti_lab.costs.terms import recorded_reflexes

if TYPE_CHECKING:
    from morti_lab.results.trace import Trace

TOLERANCE_CYCLES = 0.1
"""Locked: every leg within 0.1 of a cycle (36°) of the gait's pattern."""
HOLD_S = 1.0
"""s the errors must stay under the tolerance at the end of the trace to count as re-locked."""
REFLEX_WINDOW_S = 1.0
"""s after an onset over which reflex activity is reported."""
MERGE_GAP_S = 0.5
"""s: non-zero runs of a perturbation column closer than this are one episode."""
REFERENCE_S = 2.0
"""s before the first onset whose footfall pattern the rollout must return to."""
MIN_SWING_S = 0.02
"""s without contact before a contact counts as a new touchdown (sensor chatter is not)."""


def recovery_metrics(trace: Trace, phase_offsets: Sequence[float], frequency: float,
                     fell_at_s: float | None) -> dict[str, Any]:
    """``fell``, ``perturbations`` (episodes), ``phase_relock_s``, ``footfall_relock_s``
    (the worst episode; None when one never re-locked or the robot fell), ``relocked`` and
    ``reflex_after_<name>`` / ``reflex_after_total`` (percent of the time, mean over legs and
    episodes)."""
    onsets = episode_onsets(trace)
    result: dict[str, Any] = {"fell": fell_at_s is not None, "perturbations": len(onsets)}
    if not onsets or len(trace) < 2:
        return result
    t = np.asarray(trace["t"], dtype=float)
    relocked = True
    offsets = footfall_offsets(trace, frequency)
    reference = footfall_reference(trace, offsets, phase_offsets, onsets[0])
    for name, error in (("phase", phase_error(trace, phase_offsets)),
                        ("footfall", footfall_error(offsets, reference))):
        times = [None if fell_at_s is not None else relock_time(t, error, onset, end)
                 for onset, end in zip(onsets, [*onsets[1:], math.inf], strict=True)]
        finite = all(x is not None for x in times)
        relocked &= finite
        result[f"{name}_relock_s"] = max(times) if finite else None  # type: ignore[type-var]
    result["relocked"] = relocked
    total = 0.0
    for reflex in recorded_reflexes(trace):
        share = float(np.mean([_activity(trace, reflex, onset) for onset in onsets]))
        result[f"reflex_after_{reflex}"] = share
        total += share
    result["reflex_after_total"] = total
    return result


def episode_onsets(trace: Trace) -> list[float]:
    """Onset times (s) of the perturbation episodes of every ``perturbation_*`` column."""
    t = np.asarray(trace["t"], dtype=float)
    onsets = []
    for name, column in trace.columns.items():
        if not name.startswith("perturbation_"):
            continue
        rows = np.flatnonzero(np.asarray(column) != 0)
        if not len(rows):
            continue
        times = t[rows]
        starts = np.concatenate(([0], np.flatnonzero(np.diff(times) > MERGE_GAP_S) + 1))
        onsets += [float(times[i]) for i in starts]
    return sorted(onsets)


def phase_error(trace: Trace, phase_offsets: Sequence[float]) -> np.ndarray:
    """Per row: the largest |phase difference to FL - the gait's| over the legs, in cycles."""
    phases = trace.legs("phase") / (2.0 * math.pi)
    wanted = np.asarray(phase_offsets, dtype=float) - phase_offsets[0]
    difference = phases - phases[:, :1] - wanted
    return np.abs(_wrap(difference)).max(axis=1)


def footfall_offsets(trace: Trace, frequency: float) -> np.ndarray:
    """Per row and leg (n, 4): when the leg's latest touchdown came after FL's latest one, in
    cycles measured between FL's touchdowns (FL itself 0); NaN until it has touched down."""
    t = np.asarray(trace["t"], dtype=float)
    touchdowns = [touchdown_times(t, trace[f"contact_{leg}"]) for leg in LEGS]
    reference = touchdowns[0]
    offsets = np.full((len(t), len(LEGS)), math.nan)
    if len(reference):
        offsets[t >= reference[0], 0] = 0.0
    for leg in range(1, len(LEGS)):
        for when in touchdowns[leg]:
            before = np.searchsorted(reference, when, side="right") - 1
            if before < 0:
                continue
            start = reference[before]
            period = (reference[before + 1] - start if before + 1 < len(reference)
                      else 1.0 / frequency)
            offsets[t >= when, leg] = ((when - start) / period) % 1.0
    return offsets


def footfall_reference(trace: Trace, offsets: np.ndarray, phase_offsets: Sequence[float],
                       before_s: float) -> np.ndarray:
    """The footfall pattern (cycles after FL, per leg) the rollout kept in the
    :data:`REFERENCE_S` before ``before_s`` (circular mean), else the gait's (ψ_FL - ψ_i)."""
    t = np.asarray(trace["t"], dtype=float)
    rows = (t >= before_s - REFERENCE_S) & (t < before_s)
    gait = (phase_offsets[0] - np.asarray(phase_offsets, dtype=float)) % 1.0
    if not rows.any() or np.isnan(offsets[rows]).any():
        return gait
    angles = 2.0 * math.pi * offsets[rows]
    mean = np.arctan2(np.sin(angles).mean(axis=0), np.cos(angles).mean(axis=0))
    return (mean / (2.0 * math.pi)) % 1.0


def footfall_error(offsets: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per row: the largest |footfall offset - reference| over the legs, in cycles (NaN rows
    count as unlocked)."""
    error = np.abs(_wrap(offsets - reference)).max(axis=1)
    return np.where(np.isnan(error), math.inf, error)


def touchdown_times(t: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Times of the rows where contact begins after at least :data:`MIN_SWING_S` without."""
    down = np.asarray(contact) > 0.5
    rises = np.flatnonzero(down[1:] & ~down[:-1]) + 1
    falls = np.flatnonzero(~down[1:] & down[:-1]) + 1
    kept = []
    for row in rises:
        before = falls[falls < row]
        if not len(before) or t[row] - t[before[-1]] >= MIN_SWING_S:
            kept.append(t[row])
    return np.asarray(kept)


def relock_time(t: np.ndarray, error: np.ndarray, onset: float, end: float) -> float | None:
    """Seconds from ``onset`` until ``error`` is under the tolerance for good (before ``end``);
    None when it is not under it for the last :data:`HOLD_S` of that span."""
    inside = (t >= onset) & (t < end)
    if not inside.any():
        return None
    times, values = t[inside], error[inside]
    if times[-1] - onset < HOLD_S:
        return None
    bad = ~(values < TOLERANCE_CYCLES)
    if not bad.any():
        return 0.0
    last = int(np.flatnonzero(bad)[-1])
    if last + 1 >= len(times) or times[-1] - times[last + 1] < HOLD_S:
        return None
    return float(times[last + 1] - onset)


def _activity(trace: Trace, reflex: str, onset: float) -> float:
    window = trace.window(onset, onset + REFLEX_WINDOW_S)
    if len(window) < 2:
        return math.nan
    durations = row_durations(window["t"])
    active = window.legs(f"reflex_{reflex}") > 0.5
    return 100.0 * float(np.mean(time_average(active, durations)))


def _wrap(cycles: Any) -> Any:
    """Into [-0.5, 0.5)."""
    return (np.asarray(cycles) + 0.5) % 1.0 - 0.5
