"""Best cost of the real campaign over seeds: ``morti-lab executor=serial optimizer=<name>
seed=<s>`` for each optimiser and seed, then per optimiser the best costs, their median and
the mean ``optimizer_overhead_s``.

Runs go to ``--runs <folder>/<optimizer>-s<seed>``; a run there that finished already
(campaign.json present) is read, not repeated, so an interrupted comparison can go on.
Extra arguments are Hydra overrides given to every run.

    python benchmarks/campaign_seeds.py skopt_gp_faithful skopt_gp --seeds 5 --runs runs/seeds
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path


def campaign(optimizer: str, seed: int, run_dir: Path, overrides: list[str]) -> dict:
    """campaign.json of the run in ``run_dir``, run first unless it finished."""
    summary = run_dir / "campaign.json"
    if not summary.exists():
        command = [
            str(Path(sys.executable).with_name("morti-lab")),
            "executor=serial",
            f"optimizer={optimizer}",
            f"seed={seed}",
            *overrides,
            f"hydra.run.dir={run_dir}",
        ]
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.loads(summary.read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("optimizers", nargs="+", help="conf/optimizer names")
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0..n-1")
    parser.add_argument("--runs", type=Path, required=True, help="folder of the run directories")
    args, overrides = parser.parse_known_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs", flush=True)
    for optimizer in args.optimizers:
        bests, overheads = [], []
        for seed in range(args.seeds):
            summary = campaign(optimizer, seed, args.runs / f"{optimizer}-s{seed}", overrides)
            bests.append(summary["best_cost"])
            overheads.append(summary["optimizer_overhead_s"])
            print(
                f"  {optimizer} seed {seed}: best {summary['best_cost']:.3f} "
                f"(rollout {summary['best_index']}, {summary['n_failed']} failed), "
                f"optimizer_overhead_s {summary['optimizer_overhead_s']:.1f} "
                f"({summary.get('optimizer_cpu_s', float('nan')):.1f} s CPU), "
                f"campaign {summary['wall_time_s']:.0f} s",
                file=sys.stderr,
                flush=True,
            )
        print(
            f"{optimizer}: best cost median {statistics.median(bests):.3f} "
            f"[{', '.join(f'{b:.3f}' for b in bests)}]; optimizer_overhead_s mean "
            f"{statistics.mean(overheads):.1f} (min {min(overheads):.1f}, "
            f"max {max(overheads):.1f})",
            flush=True,
        )


if __name__ == "__main__":
    main()
