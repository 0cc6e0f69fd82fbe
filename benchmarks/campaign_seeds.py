"""Best cost of the real campaign over seeds: ``morti-lab executor=serial optimizer=<name>
seed=<s>`` for each optimiser and seed, then per optimiser the best costs, their median, the
mean ``optimizer_overhead_s`` and the campaign goals (:mod:`morti_lab.results.outcomes`): falls
in all and after the initial random rollouts, the feedback median of the first and last 30
rollouts, the feedback at the best, rollouts to a cost of 3.0, and the seeds meeting each goal.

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

from morti_lab.results.outcomes import Outcome, campaign_outcome, spread

TARGET_COST = 3.0
BLOCK = 30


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


def outcome(run_dir: Path) -> Outcome:
    """The campaign goals' figures of the finished run in ``run_dir``."""
    import yaml

    config = yaml.safe_load((run_dir / "campaign_config.yaml").read_text())
    return campaign_outcome(run_dir / "rollouts.csv", int(config["task"]["initial_random"]),
                            float(config["cost"]["failure_penalty"]), TARGET_COST, BLOCK)


def report(optimizer: str, found: list[Outcome]) -> str:
    """One line of the goals over the seeds of ``optimizer``."""
    goals = [o.goals(TARGET_COST) for o in found]
    n = len(found)
    return (
        f"{optimizer}: falls {spread([o.falls for o in found])}, after the random rollouts "
        f"{spread([o.falls_after_random for o in found])}; feedback first {BLOCK} "
        f"{spread([o.feedback_first for o in found])} -> last {BLOCK} "
        f"{spread([o.feedback_last for o in found])}, falls by >= 20 % in "
        f"{sum(g['feedback_falls'] for g in goals)}/{n}; best <= {TARGET_COST:g} in "
        f"{sum(g['best_at_target'] for g in goals)}/{n}; feedback at best <= 0.3 in "
        f"{sum(g['matched_at_best'] for g in goals)}/{n}; all three in "
        f"{sum(all(g.values()) for g in goals)}/{n}; rollouts to {TARGET_COST:g} "
        f"{spread([o.rollouts_to_target for o in found])}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("optimizers", nargs="+", help="conf/optimizer names")
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0..n-1")
    parser.add_argument("--runs", type=Path, required=True, help="folder of the run directories")
    args, overrides = parser.parse_known_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs", flush=True)
    for optimizer in args.optimizers:
        bests, overheads, found = [], [], []
        for seed in range(args.seeds):
            run_dir = args.runs / f"{optimizer}-s{seed}"
            summary = campaign(optimizer, seed, run_dir, overrides)
            found.append(outcome(run_dir))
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
        print(report(optimizer, found), flush=True)


if __name__ == "__main__":
    main()
