"""Cheap stand-ins for the ``rollout`` evaluator, each registered as an ``evaluator`` plugin under
its function's name (``task.evaluator=quadratic``) when this module is imported; a morti-lab
subprocess imports it through the entry point of :data:`PLUGIN_PATH` (on ``PYTHONPATH``).

The cost is a shifted sphere over the campaign's search-space box; ``TOY_SLEEP_S`` in the
environment makes each evaluation sleep that long. The misbehaving variants misbehave only for
points with ``hip_offset > 3`` (a tenth of the Table S6 range), so a campaign meets them now
and then.
"""

from __future__ import annotations

import math
import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.executors import prepares_with, stepping, times_stepping_only
from morti_lab.optimizers.space import SearchSpace
from morti_lab.results.result import RolloutResult

PLUGIN_PATH = Path(__file__).parent / "toy_plugin"
"""A folder whose dist-info names this module as a ``morti_lab.plugins`` entry point."""
BAD_HIP_OFFSET = 3.0
SETUP_S = 0.4
"""How long :func:`slow_setup`'s first call in a process takes outside its stepping."""
_set_up: list[int] = []


def shifted_sphere(space: SearchSpace, point: dict[str, float]) -> float:
    """Sum of squares around 0.3 of the search-space box scaled to the unit cube, times 10
    (minimum 0)."""
    lows, highs = np.asarray(space.lows), np.asarray(space.highs)
    unit = (np.asarray(space.to_values(point)) - lows) / (highs - lows)
    return float(10.0 * np.sum((unit - 0.3) ** 2))


def quadratic(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """A successful 'rollout' whose cost is a shifted sphere in the search-space box."""
    start = time.perf_counter()
    time.sleep(float(os.environ.get("TOY_SLEEP_S", "0")))
    space = SearchSpace.from_config(cfg["task"]["space"])
    cost = shifted_sphere(space, params)
    names = list(cfg["cost"]["terms"])
    terms = {name: cost / len(names) for name in names}
    return RolloutResult(
        cost=cost,
        terms=terms,
        raw_terms=dict(terms),
        failed=False,
        fell_at_s=None,
        distance_m=1.0 + cost,
        normalized_torque=2.0,
        reflex_activity={"ltd": 5.0, "etd": 1.0},
        params={**cfg["params"], **params},
        sim_time_s=1.0,
        wall_time_s=time.perf_counter() - start,
    )


def crashing(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """Kills its own process (as a segfault would) for the bad points."""
    if params["hip_offset"] > BAD_HIP_OFFSET:
        os._exit(3)
    return quadratic(cfg, params, seed, run_dir)


def raising(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """Raises for the bad points."""
    if params["hip_offset"] > BAD_HIP_OFFSET:
        raise RuntimeError("simulated rollout error")
    return quadratic(cfg, params, seed, run_dir)


def nan_cost(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """Returns a NaN cost for the bad points."""
    result = quadratic(cfg, params, seed, run_dir)
    if params["hip_offset"] > BAD_HIP_OFFSET:
        result.cost = math.nan
    return result


def hanging(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """Sleeps far past any test's time-out for the bad points."""
    if params["hip_offset"] > BAD_HIP_OFFSET:
        time.sleep(600)
    return quadratic(cfg, params, seed, run_dir)


def stubborn(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """Hangs where the soft time-out cannot reach it (SIGALRM ignored) for the bad points."""
    if params["hip_offset"] > BAD_HIP_OFFSET:
        signal.signal(signal.SIGALRM, signal.SIG_IGN)
        time.sleep(600)
    return quadratic(cfg, params, seed, run_dir)


@times_stepping_only
def slow_setup(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """Spends ``SETUP_S`` in its first call in a process before stepping (as the rollout's
    ``import mujoco`` and model build do); its stepping hangs for the bad points."""
    if os.getpid() not in _set_up:
        time.sleep(SETUP_S)
        _set_up.append(os.getpid())
    with stepping():
        if params["hip_offset"] > BAD_HIP_OFFSET:
            time.sleep(600)
        return quadratic(cfg, params, seed, run_dir)


def uneven(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """:func:`quadratic` that takes 0 to 0.15 s, the longer the larger the hip offset, so
    that rollouts started in one order finish in another."""
    low, high = cfg["task"]["space"]["hip_offset"]
    time.sleep(0.15 * (params["hip_offset"] - low) / (high - low))
    return quadratic(cfg, params, seed, run_dir)


_prepared: list[int] = []


def _prepare(cfg: dict[str, Any]) -> None:
    if cfg["params"].get("prepare_fails"):
        raise RuntimeError("simulated setup error")
    time.sleep(SETUP_S)
    _prepared.append(os.getpid())


@prepares_with(_prepare)
def prepared(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """Has a ``prepare`` that spends ``SETUP_S`` (fails with ``params.prepare_fails``); its
    result's ``extra["prepared"]`` says whether this process ran it before the rollout, and
    ``extra["nice"]`` is the process's niceness."""
    result = quadratic(cfg, params, seed, run_dir)
    result.extra["prepared"] = os.getpid() in _prepared
    result.extra["nice"] = os.nice(0)
    return result


@times_stepping_only
def unprepared_rollout(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """The ``rollout`` evaluator without its ``prepare``: a fresh worker builds the model in
    its first job."""
    from morti_lab.rollout.evaluate import evaluate

    return evaluate(cfg, params, seed, run_dir)


def tradeoff(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """Cost and normalised torque in conflict: the torque grows with the hip amplitude, which
    lowers the cost; raises for the bad points (a failed rollout)."""
    if params["hip_offset"] > BAD_HIP_OFFSET:
        raise RuntimeError("simulated rollout error")
    result = quadratic(cfg, params, seed, run_dir)
    low, high = cfg["task"]["space"]["hip_amplitude"]
    share = (params["hip_amplitude"] - low) / (high - low)
    result.cost += 4.0 * (1.0 - share) ** 2
    result.normalized_torque = 1.0 + 3.0 * share**2
    return result


for _evaluator in (quadratic, crashing, raising, nan_cost, hanging, stubborn, slow_setup, prepared,
                   unprepared_rollout, uneven, tradeoff):
    registry.register("evaluator", _evaluator.__name__, _evaluator)
