"""Signal helpers shared by the cost terms and metrics: row durations, time averages, strides,
autocorrelation, event rates. Pure numpy on column arrays; nothing here knows the trace layout.
"""

from __future__ import annotations

import numpy as np


def row_durations(t: np.ndarray) -> np.ndarray:
    """Seconds each row stands for: the gap to the next row, the median gap for the last row."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return np.zeros(len(t))
    gaps = np.diff(t)
    return np.append(gaps, np.median(gaps))


def time_average(values: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """Duration-weighted mean of each column of ``values`` (rows × k); of 0/1 values, the
    fraction of the time each column is on."""
    total = float(np.sum(durations))
    if total <= 0.0:
        return np.zeros(np.shape(values)[1:])
    return np.tensordot(durations, np.asarray(values, dtype=float), axes=(0, 0)) / total


def stride_slices(t: np.ndarray, frequency: float) -> list[slice]:
    """Row slices of the complete strides (length 1/f) from the first row; none if shorter."""
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        return []
    period = 1.0 / frequency
    span = t[-1] + row_durations(t)[-1] - t[0]
    count = int(np.floor(span / period + 1e-9))
    bounds = np.searchsorted(t, t[0] + period * np.arange(count + 1) - 1e-9)
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


def autocorrelation(signal: np.ndarray) -> np.ndarray:
    """Unbiased autocorrelation normalised to 1 at lag 0 (S21: α * α), lags 0 .. n//2.

    The signal is detrended (least-squares line removed) first; a constant signal gives zeros.
    """
    x = np.asarray(signal, dtype=float)
    n = len(x)
    x = x - np.polyval(np.polyfit(np.arange(n), x, 1), np.arange(n)) if n >= 2 else x * 0.0
    size = 1 << int(np.ceil(np.log2(max(2 * n, 2))))
    spectrum = np.fft.rfft(x, size)
    raw = np.fft.irfft(spectrum * np.conj(spectrum), size)[: n // 2 + 1]
    unbiased = raw / (n - np.arange(len(raw)))
    if unbiased[0] <= 0.0:
        return np.zeros(len(raw))
    return unbiased / unbiased[0]


def correlation_peaks(correlation: np.ndarray, threshold: float) -> np.ndarray:
    """Lag indices of the autocorrelation maxima: the highest lag of each positive lobe (a run of
    R > 0) after the one at lag 0, kept where it reaches ``threshold``.

    Splitting at zero crossings gives one maximum per period, however noisy the estimate is
    near the threshold; slivers of a lobe split by noise near zero stay below the threshold.
    """
    positive = np.concatenate(([False], correlation > 0.0, [False]))
    edges = np.diff(positive.astype(int))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    peaks = [
        start + int(np.argmax(correlation[start:end]))
        for start, end in zip(starts, ends, strict=True)
        if start > 0
    ]
    return np.array([lag for lag in peaks if correlation[lag] >= threshold], dtype=int)


def event_rate(times: np.ndarray, duration: float, frequency: float) -> float:
    """Events per stride: (k − 1) intervals over the span of k ≥ 2 events, else k over the window.

    Counting between the first and the last event keeps the window edges from adding or losing
    an event: an event that repeats once per stride gives exactly 1.
    """
    if len(times) >= 2 and times[-1] > times[0]:
        return (len(times) - 1) / ((times[-1] - times[0]) * frequency)
    return len(times) / (duration * frequency) if duration > 0.0 else 0.0
