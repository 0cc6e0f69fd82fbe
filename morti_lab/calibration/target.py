"""What a calibration fits to, and how far a rollout is from it.

A :class:`Target` holds wanted values of named features of a rollout: weighted cost terms
(``term_<name>``), ``x_body_m``, reflex activities (``reflex_<name>``, %) and trace features
(``mean_height_m``, ``mean_pitch_deg``, ``duty_<leg>``). ``task.target=paper`` wants the
weighted terms of the paper's simulated optimum (Results, Fig. 5b); ``task.target=<run dir>``
wants the features of a recorded rollout (``result.json`` and, for trace features,
``trace.csv``) from another backend or the robot.

The error of a rollout is the weighted mean of e_k = |achieved_k − wanted_k| / tol_k with
tol_k = max(relative · |wanted_k|, absolute_k): e_k ≤ 1 means the feature is met.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from morti_lab import LEGS
from morti_lab.results.rollout_result import RolloutResult
from morti_lab.results.trace import Trace

RESULT_FILE = "result.json"
TRACE_FILE = "trace.csv"

PAPER_TERMS = {
    "distance": 1.67,
    "pitch": 0.80,
    "feedback": 0.13,
    "contact": 0.03,
    "periodicity": 0.0,
}
"""Weighted terms of the paper's simulated optimum (Results; they sum to 2.63 against 2.59)."""

RELATIVE_TOLERANCE = 0.25
"""Share of a wanted value within which a feature is met (with the absolute floors below)."""

ABSOLUTE_TOLERANCE = {
    "term": 0.1,
    "x_body_m": 0.25,
    "reflex": 1.0,
    "mean_height_m": 0.005,
    "mean_pitch_deg": 1.0,
    "duty": 0.03,
}
"""Least tolerance per kind of feature, in its units (weighted term, m, %, m, deg, share)."""


@dataclass(frozen=True)
class Target:
    """Wanted feature values, where they come from, and each feature's weight in the error."""

    source: str  # "paper" or the run directory
    wanted: dict[str, float]  # feature -> wanted value
    weights: dict[str, float]  # feature -> weight in the error (default 1)

    def tolerance(self, feature: str) -> float:
        kind = (
            feature.split("_", 1)[0]
            if feature.startswith(("term_", "reflex_", "duty_"))
            else feature
        )
        return max(RELATIVE_TOLERANCE * abs(self.wanted[feature]), ABSOLUTE_TOLERANCE[kind])

    def errors(self, achieved: dict[str, float]) -> dict[str, float]:
        """e_k per feature (inf where the rollout lacks it or it is not finite)."""
        out = {}
        for feature, wanted in self.wanted.items():
            value = achieved.get(feature, math.nan)
            ok = value is not None and math.isfinite(value)
            out[feature] = abs(value - wanted) / self.tolerance(feature) if ok else math.inf
        return out

    def error(self, achieved: dict[str, float]) -> float:
        """The weighted mean of :meth:`errors`."""
        errors = self.errors(achieved)
        total = sum(self.weights[f] for f in errors)
        return float(sum(self.weights[f] * e for f, e in errors.items()) / total)


def load_target(
    source: str, weights: dict[str, float] | None = None, entrainment_s: float = 10.0
) -> Target:
    """The target ``paper`` or that of a run directory (its trace features measured after
    ``entrainment_s`` unless its result.json records its own); :class:`ValueError` with one
    line that names the file when it cannot be used."""
    if source == "paper":
        wanted = {f"term_{name}": value for name, value in PAPER_TERMS.items()}
    else:
        wanted = _recorded(Path(source), entrainment_s)
    weights = dict(weights or {})
    unknown = sorted(set(weights) - set(wanted))
    if unknown:
        raise ValueError(
            f"weights name features the target lacks: {', '.join(unknown)}; "
            f"target features: {', '.join(wanted)}"
        )
    return Target(source, wanted, {f: float(weights.get(f, 1.0)) for f in wanted})


def achieved_features(
    result: RolloutResult, trace: Trace | None, entrainment_s: float
) -> dict[str, float]:
    """Every feature a target may want, measured on one rollout."""
    features = {f"term_{k}": v for k, v in result.terms.items()}
    features["x_body_m"] = result.x_body_m
    features.update({f"reflex_{k}": v for k, v in result.reflex_activity.items()})
    if trace is not None and len(trace):
        features.update(trace_features(trace.window(entrainment_s)))
    return features


def trace_features(window: Trace) -> dict[str, float]:
    """Mean body height (m) and pitch (deg), and each leg's measured duty factor (share of the
    window in contact)."""
    if len(window) == 0:
        return {}
    features = {
        "mean_height_m": float(np.mean(window["z"])),
        "mean_pitch_deg": float(np.mean(window["pitch"])),
    }
    contact = window.legs("contact") > 0.5
    features.update({f"duty_{leg}": float(contact[:, i].mean()) for i, leg in enumerate(LEGS)})
    return features


def _recorded(run_dir: Path, entrainment_s: float) -> dict[str, float]:
    result_file = run_dir / RESULT_FILE
    if not run_dir.is_dir():
        raise ValueError(f"{run_dir}: no such run directory (or 'paper')")
    if not result_file.is_file():
        raise ValueError(f"{run_dir}: not a rollout run directory (no {RESULT_FILE})")
    try:
        result = json.loads(result_file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{result_file}: not readable JSON ({error})") from None
    if not isinstance(result, dict) or not isinstance(result.get("terms"), dict):
        raise ValueError(f"{result_file}: has no 'terms' mapping of a rollout result")
    if result.get("failed"):
        raise ValueError(f"{result_file}: the recorded rollout failed; it is no target")
    wanted: dict[str, Any] = {f"term_{k}": v for k, v in result["terms"].items()}
    wanted["x_body_m"] = result.get("x_body_m")
    wanted.update({f"reflex_{k}": v for k, v in (result.get("reflex_activity") or {}).items()})
    trace_file = run_dir / TRACE_FILE
    if trace_file.is_file():
        try:
            trace = Trace.from_csv(trace_file)
        except Exception as error:  # pandas raises many kinds for a damaged file
            raise ValueError(f"{trace_file}: not a readable trace ({error})") from None
        extra = result.get("extra") if isinstance(result.get("extra"), dict) else {}
        wanted.update(
            trace_features(trace.window(float(extra.get("entrainment_s", entrainment_s))))
        )
    bad = [k for k, v in wanted.items() if not isinstance(v, int | float) or not math.isfinite(v)]
    if bad:
        raise ValueError(f"{result_file}: no finite value for {', '.join(bad)}")
    return {k: float(v) for k, v in wanted.items()}
