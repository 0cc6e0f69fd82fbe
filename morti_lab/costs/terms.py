"""The cost terms J_j of S18–S23, each a registered ``cost_term`` plugin with its weight w_j.

A term is ``fn(options, window, *, frequency) -> float``: the unweighted J_j of the evaluated
window of a trace (a :class:`~morti_lab.results.trace.Trace`) at CPG frequency ``frequency`` (Hz).
Every option schema carries ``weight`` (default: Table S3) and the term's own options.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from morti_lab import LEGS, registry
from morti_lab.config import RangeError, check_range, defaults_from
from morti_lab.costs.signals import (
    autocorrelation,
    correlation_peaks,
    event_rate,
    row_durations,
    stride_slices,
    time_average,
)
from morti_lab.registry import did_you_mean

if TYPE_CHECKING:
    from morti_lab.results.trace import Trace

@dataclass(frozen=True)
@defaults_from("cost/paper.yaml", "terms.feedback")
class FeedbackOptions:
    weight: float  # w_feedback (Table S3)
    reflexes: tuple[str, ...] | None  # reflexes whose activity counts; null: every recorded
    reflex_weights: dict[str, float]  # factor per reflex (default 1)

    def __post_init__(self) -> None:
        check_range(self, "weight", 0.0)
        if self.reflexes is not None and not self.reflexes:
            raise RangeError("reflexes", list(self.reflexes), "must name at least one reflex")
        known = registry.names("reflex")
        for name, factor in self.reflex_weights.items():
            if name not in known:
                raise RangeError(f"reflex_weights.{name}", factor,
                                 f"unknown reflex{did_you_mean(name, known)}; known: "
                                 f"{', '.join(known)}")
            if factor < 0.0:
                raise RangeError(f"reflex_weights.{name}", factor, "must lie in [0, inf]")


@registry.register("cost_term", "feedback", schema=FeedbackOptions)
def feedback(options: FeedbackOptions, window: Trace, *, frequency: float) -> float:
    """S18: mean fraction of time a leg has feedback active, summed over the counted reflexes.

    J = (1/(n·T)) · Σ_legs Σ_t Σ_r w_r·r_r·Δt over the reflexes r of ``reflexes`` (default: every
    reflex the trace records, r_ETO + r_ETD + r_LTO + r_LTD for the paper's, and a third party's
    too), w_r from ``reflex_weights`` (default 1). Dimensionless: the "average percentage of
    active feedback per step and leg" as a fraction (Table S3's range 0–1; the reflexes act in
    different parts of the step cycle). S18 as printed also divides by f, which makes it seconds
    per step; at the paper's f = 1 Hz both agree.
    """
    durations = row_durations(window["t"])
    names = recorded_reflexes(window) if options.reflexes is None else options.reflexes
    if not names:
        raise ValueError("the trace has no reflex_<name>_<leg> columns; reflexes recorded: none")
    weights = options.reflex_weights
    active = sum(_reflex_block(window, name) if weights.get(name, 1.0) == 1.0
                 else weights[name] * _reflex_block(window, name) for name in names)
    return float(np.mean(time_average(active, durations)))


DISTANCE_ORIGINS = ("start", "window")


@dataclass(frozen=True)
@defaults_from("cost/paper.yaml", "terms.distance")
class DistanceOptions:
    weight: float  # w_distance (Table S3)
    origin: str  # x_body from where the rollout started (S19) or the window's start

    def __post_init__(self) -> None:
        check_range(self, "weight", 0.0)
        if self.origin not in DISTANCE_ORIGINS:
            raise RangeError("origin", self.origin, f"must be one of {', '.join(DISTANCE_ORIGINS)}")


@registry.register("cost_term", "distance", schema=DistanceOptions)
def distance(options: DistanceOptions, window: Trace, *, frequency: float) -> float:
    """S19: J = 1/x_body (1/m); inf when x_body ≤ 0.

    ``origin: start`` (the paper's "we use body position"): x_body is the body x at the window's
    end measured from where the rollout started (:func:`body_position`); ``origin: window``: the
    x travelled inside the window (:func:`distance_travelled`).
    """
    x = body_position(window) if options.origin == "start" else distance_travelled(window)
    return 1.0 / x if x > 0.0 else math.inf


@dataclass(frozen=True)
@defaults_from("cost/paper.yaml", "terms.periodicity")
class PeriodicityOptions:
    weight: float  # w_periodicity (Table S3)
    max_harmonic: int  # pitch oscillating k ≤ this many times per stride counts as periodic
    min_correlation: float  # autocorrelation maxima below this are not periods
    flat_range_deg: float  # a detrended pitch range below this (deg) is a still body: J = 0

    def __post_init__(self) -> None:
        check_range(self, "weight", 0.0)
        check_range(self, "max_harmonic", 1)
        check_range(self, "min_correlation", 0.0, 1.0)
        check_range(self, "flat_range_deg", 0.0)


@registry.register("cost_term", "periodicity", schema=PeriodicityOptions)
def periodicity(options: PeriodicityOptions, window: Trace, *, frequency: float) -> float:
    """S21–S23: RMS mismatch (Hz) between the stride frequency implied by pitch and f_cpg.

    The maxima of the pitch autocorrelation (S21) above ``min_correlation`` give pitch periods
    (their spacings, from lag 0); each f_i = 1/spacing (S22). A body pitching k times per stride
    implies the stride frequency f_i/k, so e_i = min_{k ≤ max_harmonic} |f_i/k − f_cpg| and
    J = sqrt(mean e_i²) (S23). No maximum (aperiodic pitch) gives J = f_cpg, as f_pitch = 0.
    """
    pitch = np.asarray(window["pitch"], dtype=float)
    if len(pitch) < 4:
        return frequency
    trend = np.polyval(np.polyfit(window["t"], pitch, 1), window["t"])
    if np.ptp(pitch - trend) < options.flat_range_deg:
        return 0.0
    peaks = correlation_peaks(autocorrelation(pitch), options.min_correlation)
    if len(peaks) == 0:
        return frequency
    step = float(np.median(np.diff(window["t"])))
    pitch_frequencies = 1.0 / (np.diff(np.concatenate(([0], peaks))) * step)
    harmonics = np.arange(1, options.max_harmonic + 1)
    errors = np.min(np.abs(pitch_frequencies[:, None] / harmonics[None, :] - frequency), axis=1)
    return float(np.sqrt(np.mean(errors**2)))


@dataclass(frozen=True)
@defaults_from("cost/paper.yaml", "terms.contact")
class ContactOptions:
    weight: float  # w_contact (Table S3)
    nominal_switches: float  # contact switches per stride of a clean step: touchdown, toe-off

    def __post_init__(self) -> None:
        check_range(self, "weight", 0.0)
        check_range(self, "nominal_switches", 0.0)


@registry.register("cost_term", "contact", schema=ContactOptions)
def contact(options: ContactOptions, window: Trace, *, frequency: float) -> float:
    """S20: mean over legs of |contact switches per stride − nominal_switches|.

    Switches per stride = touchdowns per stride + toe-offs per stride, each counted between its
    first and last occurrence in the window (:func:`event_rate`). A clean step gives 0; an extra
    touchdown-and-lift (skipping) per stride gives 2; a dragging foot (never lifts) gives 2.
    """
    t = np.asarray(window["t"], dtype=float)
    duration = float(np.sum(row_durations(t)))
    in_contact = window.legs("contact") > 0.5
    changes = np.diff(in_contact.astype(int), axis=0)
    deviations = []
    for leg in range(in_contact.shape[1]):
        touchdowns = t[1:][changes[:, leg] > 0]
        toe_offs = t[1:][changes[:, leg] < 0]
        switches = event_rate(touchdowns, duration, frequency) + event_rate(
            toe_offs, duration, frequency
        )
        deviations.append(abs(switches - options.nominal_switches))
    return float(np.mean(deviations))


@dataclass(frozen=True)
@defaults_from("cost/paper.yaml", "terms.pitch")
class PitchOptions:
    weight: float  # w_pitch = 180°/(5π): rad weighted as degrees/5

    def __post_init__(self) -> None:
        check_range(self, "weight", 0.0)


@registry.register("cost_term", "pitch", schema=PitchOptions)
def pitch(options: PitchOptions, window: Trace, *, frequency: float) -> float:
    """S23 (second): mean over complete strides of (max − min) body pitch, in radians.

    Strides are consecutive 1/f_cpg slices from the window start; a window shorter than one
    stride uses its whole range.
    """
    angle = np.deg2rad(np.asarray(window["pitch"], dtype=float))
    strides = stride_slices(window["t"], frequency) or [slice(0, len(angle))]
    return float(np.mean([np.ptp(angle[rows]) for rows in strides]))


@dataclass(frozen=True)
@defaults_from("cost/paper.yaml", "mount_terms.free.roll")
class RollOptions:
    weight: float  # w_roll = w_pitch: rad weighted as degrees/5

    def __post_init__(self) -> None:
        check_range(self, "weight", 0.0)


@registry.register("cost_term", "roll", schema=RollOptions)
def roll(options: RollOptions, window: Trace, *, frequency: float) -> float:
    """A free mount's roll, as the pitch term: mean over complete strides of (max − min) body
    roll, in radians (a trot rocks about its diagonals; a rail holds it at 0)."""
    angle = np.deg2rad(np.asarray(_free_column(window, "roll", term="roll"), dtype=float))
    strides = stride_slices(window["t"], frequency) or [slice(0, len(angle))]
    return float(np.mean([np.ptp(angle[rows]) for rows in strides]))


@dataclass(frozen=True)
@defaults_from("cost/paper.yaml", "mount_terms.free.lateral")
class LateralOptions:
    weight: float  # w_lateral: sideways drift per metre walked

    def __post_init__(self) -> None:
        check_range(self, "weight", 0.0)


@registry.register("cost_term", "lateral", schema=LateralOptions)
def lateral(options: LateralOptions, window: Trace, *, frequency: float) -> float:
    """A free mount's sideways drift: |Δy| / |Δx| over the window (dimensionless; 0 for a
    straight walk, 1 for a walk at 45° off its heading)."""
    y = np.asarray(_free_column(window, "y", term="lateral"), dtype=float)
    x = np.asarray(window["x"], dtype=float)
    if len(y) < 2:
        return 0.0
    return float(abs(y[-1] - y[0]) / max(abs(x[-1] - x[0]), 1e-9))


def _free_column(window: Trace, name: str, *, term: str) -> np.ndarray:
    try:
        return window[name]
    except KeyError:
        raise KeyError(f"cost term {term!r} reads the trace's {name!r} column, which only a "
                       f"free mount records (robot.mount=free)") from None


def body_position(window: Trace) -> float:
    """x_body of S19: body x at the last row of ``window`` minus the rollout's start x (m).

    The start is ``window.meta["x_start"]`` (set by the rollout, kept by :meth:`Trace.window`).
    """
    x = np.asarray(window["x"], dtype=float)
    return float(x[-1] - window.meta["x_start"]) if len(x) else 0.0


def distance_travelled(window: Trace) -> float:
    """Body x at the last row minus body x at the first row of ``window`` (m)."""
    x = np.asarray(window["x"], dtype=float)
    return float(x[-1] - x[0]) if len(x) else 0.0


def _reflex_block(window: Trace, name: str) -> np.ndarray:
    column = f"reflex_{name}"
    try:
        return window.legs(column) > 0.5
    except KeyError:
        known = ", ".join(recorded_reflexes(window)) or "none"
        raise ValueError(f"the trace has no {column}_<leg> columns; reflexes recorded: {known}"
                         ) from None


def recorded_reflexes(trace: Trace) -> list[str]:
    """Reflex names with a ``reflex_<name>_<leg>`` column for the first leg, in column order."""
    suffix = f"_{LEGS[0]}"
    return [
        key[len("reflex_"): -len(suffix)]
        for key in trace.columns
        if key.startswith("reflex_") and key.endswith(suffix)
    ]
