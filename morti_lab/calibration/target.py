"""What a calibration fits to, and how far a rollout is from it.

A :class:`Target` holds wanted values of named features of a rollout: weighted cost terms
(``term_<name>``), ``x_body_m``, reflex activities (``reflex_<name>``, %) and trace features
(``mean_height_m``, ``mean_pitch_deg``, ``duty_<leg>``). ``task.target=<name>`` wants a target
declared in ``task.targets`` (:class:`DeclaredTarget`: the paper's simulated optimum, ``paper``,
and its hardware rollouts, ``paper_hardware``); ``task.target=<run dir>`` wants the features of
a recorded rollout (``result.json`` and, for trace features, ``trace.csv``) from another backend
or the robot.

The error of a rollout is the weighted mean of e_k = |achieved_k − wanted_k| / tol_k with
tol_k the feature's declared standard deviation, else max(relative · |wanted_k|, absolute_k):
e_k ≤ 1 means the feature is met.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from morti_lab import LEGS
from morti_lab.config import RangeError, _config_file, build
from morti_lab.results.result import RolloutResult
from morti_lab.results.trace import Trace

RESULT_FILE = "result.json"
TRACE_FILE = "trace.csv"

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
class DeclaredTarget:
    """One entry of ``task.targets``: a target given by its numbers, not by a run directory."""

    about: str  # what the numbers are and where they come from
    features: dict[str, Any]  # feature -> wanted value, or {mean, sd}: the sd is its tolerance
    weights: dict[str, float] | None = None  # feature -> weight (None or left out: 1)
    params: dict[str, float] | None = None  # CPG parameters it was measured at (None: params.*)
    calibration: str | None = None  # the calibration group's option whose free keys fit it
    seeds: int | None = None  # rollouts per point (seeds seed, seed+1, ...; None: 1), averaged

    def __post_init__(self) -> None:
        object.__setattr__(self, "weights", dict(self.weights or {}))
        object.__setattr__(self, "params", dict(self.params or {}))
        object.__setattr__(self, "seeds", 1 if self.seeds is None else self.seeds)
        if not self.features:
            raise RangeError("features", {}, "name at least one feature")
        for name, value in self.features.items():
            mean, sd = _mean_sd(value)
            if not math.isfinite(mean) or not (sd is None or (math.isfinite(sd) and sd > 0)):
                raise RangeError(f"features.{name}", value, "a number, or {mean, sd} with sd > 0")
        unknown = sorted(set(self.weights) - set(self.features))
        if unknown:
            raise RangeError("weights", self.weights, f"name its features only, not {unknown}")
        if self.seeds < 1:
            raise RangeError("seeds", self.seeds, "at least 1")

    @property
    def wanted(self) -> dict[str, float]:
        return {name: _mean_sd(value)[0] for name, value in self.features.items()}

    @property
    def sd(self) -> dict[str, float]:
        """The declared standard deviations (the features' tolerances)."""
        out = {}
        for name, value in self.features.items():
            sd = _mean_sd(value)[1]
            if sd is not None:
                out[name] = sd
        return out


def _mean_sd(value: Any) -> tuple[float, float | None]:
    if isinstance(value, dict):
        if set(value) != {"mean", "sd"}:
            return math.nan, None
        return float(value["mean"]), float(value["sd"])
    return float(value), None


def declared_targets(node: Any = None) -> dict[str, DeclaredTarget]:
    """The targets of ``task.targets`` (``node``; default: conf/task/calibrate.yaml's), built
    and checked; :class:`ValueError` naming the target and key when one is malformed."""
    if node is None:
        node = _config_file("morti_lab.conf", "task/calibrate.yaml")["targets"]
    out = {}
    for name, options in dict(node or {}).items():
        try:
            out[str(name)] = build(DeclaredTarget, dict(options or {}), f"task.targets.{name}")
        except Exception as error:  # ConfigError or RangeError: one line naming the key
            raise ValueError(str(error)) from None
    return out


@dataclass(frozen=True)
class Target:
    """Wanted feature values, where they come from, and each feature's weight in the error."""

    source: str  # a declared target's name or the run directory
    wanted: dict[str, float]  # feature -> wanted value
    weights: dict[str, float]  # feature -> weight in the error (default 1)
    sd: dict[str, float] = field(default_factory=dict)  # feature -> declared sd (its tolerance)
    seeds: int = 1  # rollouts per point whose features are averaged

    def tolerance(self, feature: str) -> float:
        if feature in self.sd:
            return self.sd[feature]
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
    source: str,
    weights: dict[str, float] | None = None,
    entrainment_s: float = 10.0,
    declared: dict[str, DeclaredTarget] | None = None,
) -> Target:
    """The declared target named ``source`` (``declared``, default :func:`declared_targets`)
    or that of a run directory (its trace features measured after ``entrainment_s`` unless its
    result.json records its own); ``weights`` override the declared ones. :class:`ValueError`
    with one line that names the file when it cannot be used."""
    declared = declared_targets() if declared is None else declared
    if source in declared:
        entry = declared[source]
        weights = {**entry.weights, **(weights or {})}
        wanted = entry.wanted
    else:
        wanted = _recorded(Path(source), entrainment_s, declared)
        entry = None
    weights = dict(weights or {})
    unknown = sorted(set(weights) - set(wanted))
    if unknown:
        raise ValueError(
            f"weights name features the target lacks: {', '.join(unknown)}; "
            f"target features: {', '.join(wanted)}"
        )
    weights = {f: float(weights.get(f, 1.0)) for f in wanted}
    if entry is None:
        return Target(source, wanted, weights)
    return Target(source, wanted, weights, entry.sd, entry.seeds)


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


def _recorded(
    run_dir: Path, entrainment_s: float, declared: dict[str, DeclaredTarget]
) -> dict[str, float]:
    result_file = run_dir / RESULT_FILE
    if not run_dir.is_dir():
        names = ", ".join(f"'{name}'" for name in sorted(declared))
        raise ValueError(f"{run_dir}: no such run directory (or a declared target: {names})")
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
