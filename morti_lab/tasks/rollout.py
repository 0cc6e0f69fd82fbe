"""``task=rollout``: one rollout of the composed config (the paper's protocol, ``rollout.*``):
result.json and trace.csv in the run directory, optionally a video or the interactive viewer, or
one rollout per seed of ``task.seeds``. The rollout itself is :mod:`morti_lab.rollout`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.config import RangeError, check_range, defaults_from
from morti_lab.results.result import RolloutResult
from morti_lab.results.summary import SEED_PREFIX
from morti_lab.rollout import check_params_file, evaluate, rollout_inputs, setup_for
from morti_lab.run_spec import RunSpec

VIDEO_FILE = "rollout.mp4"


@dataclass(frozen=True)
@defaults_from("task/rollout.yaml")
class RolloutOptions:
    params_file: str | None  # a best_params.yaml whose keys override params.*
    write_trace: bool  # write trace.csv beside result.json
    render: bool  # write rollout.mp4 (MuJoCo's offscreen renderer, headless)
    render_fps: int  # frames per simulated second of rollout.mp4
    viewer: bool  # show the rollout in MuJoCo's interactive viewer (needs a desktop)
    seeds: tuple[int, ...] | None  # roll out each of these seeds into seed_<s>/ (not `seed`)

    def __post_init__(self) -> None:
        check_range(self, "render_fps", 1, 240)
        check_params_file(self)
        if self.seeds is not None:
            if not self.seeds or len(set(self.seeds)) != len(self.seeds):
                raise RangeError("seeds", list(self.seeds), "name distinct seeds, at least one")
            if self.render or self.viewer:
                raise RangeError("seeds", list(self.seeds),
                                 "render one seed at a time (task.render, task.viewer)")


def summary_lines(result: RolloutResult) -> list[str]:
    """A short human summary of a rollout."""
    evaluated = result.sim_time_s
    lines = [
        f"cost {result.cost:.4g}" + (f"  FAILED: {result.failure_reason}" if result.failed else ""),
        "terms " + "  ".join(f"{k} {v:.3g}" for k, v in result.terms.items()),
        f"distance {result.distance_m:.3f} m in the evaluated window; "
        f"x_body {result.x_body_m:.3f} m from the start (S19)",
        "fell " + ("no" if result.fell_at_s is None else f"at {result.fell_at_s:.2f} s"),
        "reflex activity % " + "  ".join(f"{k} {v:.1f}" for k, v in result.reflex_activity.items()),
        f"normalised torque {result.normalized_torque:.3g} N m s/m",
        f"simulated {evaluated:.2f} s in {result.wall_time_s:.2f} s wall "
        f"(realtime factor {result.extra.get('realtime_factor', math.nan):.1f})",
    ]
    speed = result.extra.get("speed_m_s")
    if speed is not None:
        lines.insert(3, f"speed {speed:.3f} m/s")
    return lines


def run_seeds(spec: RunSpec, plain: dict[str, Any], params: dict[str, float],
              seeds: tuple[int, ...], run_dir: Path) -> float:
    """One rollout per seed into ``run_dir/seed_<s>/`` (summary.csv reads them as one row per
    seed), the backend built once; prints each weighted term's mean ± sd over the seeds and
    returns the mean cost."""
    results = []
    for seed in seeds:
        result = evaluate(plain, params, seed, run_dir / f"{SEED_PREFIX}{seed}", spec)
        results.append(result)
        fell = "" if result.fell_at_s is None else f", fell at {result.fell_at_s:.2f} s"
        print(f"seed {seed}: cost {result.cost:.4g}, {result.distance_m:.3f} m{fell}")
    for line in seed_summary_lines(results):
        print(line)
    return float(sum(r.cost for r in results) / len(results))


def seed_summary_lines(results: list[RolloutResult]) -> list[str]:
    """How many rollouts walked, and each weighted term's mean ± sample sd over those (the mean
    alone for one)."""
    walked = [r for r in results if not r.failed]
    lines = [f"{len(walked)} of {len(results)} seeds walked; weighted terms, mean ± sd:"]
    if not walked:
        return lines
    for name in walked[0].terms:
        values = np.array([r.terms[name] for r in walked], dtype=float)
        sd = f" ± {values.std(ddof=1):.3g}" if len(values) > 1 else ""
        lines.append(f"  {name} {values.mean():.4g}{sd}")
    return lines


@registry.register("task", "rollout", schema=RolloutOptions)
def run_rollout(spec: RunSpec, cfg: Any, run_dir: Path) -> float:
    """One rollout of the composed config: result.json and trace.csv in the run directory."""
    options: RolloutOptions = spec.task.options
    plain, params = rollout_inputs(cfg, options.params_file)
    if options.seeds is not None:
        return run_seeds(spec, plain, params, options.seeds, run_dir)
    from morti_lab.plots.video import watch

    setup = setup_for(plain, spec=spec)
    video = run_dir / VIDEO_FILE if options.render else None
    with watch(setup.backend, video, options.render_fps, options.viewer,
               recorder=setup.recorder) as observers:
        setup.observers[:] = observers
        result = evaluate(plain, params, spec.seed, run_dir, spec)
    for line in summary_lines(result):
        print(line)
    return result.cost
