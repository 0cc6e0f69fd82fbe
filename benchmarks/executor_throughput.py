"""Rollout throughput of the executors: serial vs process (and ray) on the same jobs.

The default job is a CPU-bound fake rollout of about ``--work-s`` seconds (pure Python
arithmetic, no sleeping); ``--real`` runs the MuJoCo rollout of the default config instead,
with ``--sim-s`` simulated seconds (half entrainment, half evaluated). Prints rollouts per
second for each executor, the ratio to serial and the parallel efficiency (the share of the
elapsed time the workers spent inside rollouts: on a busy machine the ratio shrinks with the
CPU the workers get, the efficiency shows the executor's own cost).

    python benchmarks/executor_throughput.py --jobs 20 --workers 2
    python benchmarks/executor_throughput.py --real --jobs 10 --workers 2
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import Any

from morti_lab import registry
from morti_lab.config import build
from morti_lab.executors import Evaluation, Job
from morti_lab.results.result import RolloutResult


def busy(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path | None = None
) -> RolloutResult:
    """A fake rollout: ``cfg["task"]["loops"]`` iterations of float arithmetic."""
    start = time.perf_counter()
    x = params["hip_offset"]
    for i in range(cfg["task"]["loops"]):
        x = (x * 1.0000001 + i) % 7.0
    return RolloutResult(
        cost=x,
        terms={},
        raw_terms={},
        failed=False,
        fell_at_s=None,
        distance_m=1.0,
        normalized_torque=1.0,
        reflex_activity={},
        params=dict(params),
        sim_time_s=0.0,
        wall_time_s=time.perf_counter() - start,
    )


def calibrate(work_s: float) -> int:
    """Loop count of ``busy`` that takes about ``work_s`` seconds here."""
    loops = 200_000
    start = time.perf_counter()
    busy({"task": {"loops": loops}}, {"hip_offset": 0.1}, 0)
    return int(loops * work_s / (time.perf_counter() - start))


def real_config(sim_s: float) -> dict[str, Any]:
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    overrides = [f"rollout.entrainment_s={sim_s / 2}", f"rollout.evaluation_s={sim_s / 2}"]
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    return {k: v for k, v in OmegaConf.to_container(cfg, resolve=True).items() if k != "hydra"}


def throughput(
    name: str, options: dict, evaluation: Evaluation, jobs: list[Job]
) -> tuple[float, float]:
    """(rollouts per second, parallel efficiency) once the workers are up (one warm-up job per
    worker first). Efficiency = the rollouts' own wall time / (workers x elapsed): the share of
    the elapsed time the workers spent inside rollouts, whatever CPU the machine gave them."""
    plugin = registry.get("executor", name)
    with plugin.factory(build(plugin.schema, options, "executor"), evaluation) as executor:
        executor.map([Job(-1 - i, jobs[0].params, 0) for i in range(executor.workers)])
        start = time.perf_counter()
        outcomes = executor.map(jobs)
        elapsed = time.perf_counter() - start
        busy = sum(o.wall_time_s for o in outcomes)
        return len(jobs) / elapsed, busy / (executor.workers * elapsed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=20, help="rollouts per executor")
    parser.add_argument("--workers", type=int, default=2, help="workers of the parallel executors")
    parser.add_argument("--work-s", type=float, default=0.3, help="seconds of one fake rollout")
    parser.add_argument("--real", action="store_true", help="run the MuJoCo rollout instead")
    parser.add_argument("--sim-s", type=float, default=20.0, help="simulated seconds with --real")
    parser.add_argument("--ray", action="store_true", help="also measure executor=ray")
    args = parser.parse_args()
    if args.real:
        from morti_lab.rollout import evaluate

        evaluation = Evaluation(evaluate, real_config(args.sim_s), 100.0)
        what = f"MuJoCo rollout of {args.sim_s:g} simulated s"
    else:
        loops = calibrate(args.work_s)
        evaluation = Evaluation(busy, {"task": {"loops": loops}}, 100.0)
        what = f"CPU-bound fake rollout of ~{args.work_s:g} s ({loops} loops)"
    jobs = [Job(i, {"hip_offset": 0.01 * i}, 0) for i in range(args.jobs)]
    print(f"{args.jobs} jobs of a {what}")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    serial, efficiency = throughput("serial", {}, evaluation, jobs)
    print(f"serial: {serial:.2f} rollouts/s, efficiency {efficiency:.0%}", flush=True)
    parallel = [("process", {"workers": args.workers})]
    if args.ray:
        parallel.append(("ray", {"workers": args.workers}))
    for name, options in parallel:
        rate, efficiency = throughput(name, options, evaluation, jobs)
        print(
            f"{name} workers={args.workers}: {rate:.2f} rollouts/s, {rate / serial:.2f}x serial, "
            f"efficiency {efficiency:.0%}",
            flush=True,
        )


if __name__ == "__main__":
    main()
