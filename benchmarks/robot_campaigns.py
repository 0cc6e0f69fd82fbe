"""The default campaign on each robot and mount over seeds: ``morti-lab robot=<r>
robot.mount=<m> seed=<s>`` (two workers, as the README's campaign), beside the cost of the
robot's default parameters (``task=rollout``). Per run: the best cost, the weighted feedback
median of the first and the last 30 rollouts, the falls and the wall time; per robot and
mount, in how many seeds the matching holds (feedback median down by 20 % or more and a best
cost below the default parameters' cost).

Runs go to ``--runs <folder>/<robot>-<mount>-s<seed>``; a run that finished (campaign.json
present) is read, not repeated. Extra arguments are Hydra overrides given to every run.

    python benchmarks/robot_campaigns.py morti:rail a1:rail a1:free --seeds 5 --runs runs/robots
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

import pandas as pd

from morti_lab.plots.campaign import failed_mask, summary

MORTI_LAB = str(Path(sys.executable).with_name("morti-lab"))


def run(run_dir: Path, done: str, overrides: list[str]) -> dict:
    """The ``done`` JSON of the run in ``run_dir``, run first unless it finished."""
    if not (run_dir / done).exists():
        subprocess.run([MORTI_LAB, *overrides, f"hydra.run.dir={run_dir}"], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.loads((run_dir / done).read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="+", help="robot:mount pairs (morti:rail, a1:free)")
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0..n-1")
    parser.add_argument("--runs", type=Path, required=True, help="folder of the run directories")
    args, overrides = parser.parse_known_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs", flush=True)
    print("| robot | mount | seed | default cost | best cost | feedback median, first 30 -> "
          "last 30 | change | falls (first 30) | wall s |")
    print("|---|---|---|---|---|---|---|---|---|")
    totals = []
    for pair in args.robots:
        robot, _, mount = pair.partition(":")
        robot_keys = [f"robot={robot}", f"robot.mount={mount or 'rail'}", *overrides]
        default = run(args.runs / f"{robot}-{mount}-default", "result.json",
                      ["task=rollout", *robot_keys])["cost"]
        held, walls = 0, []
        for seed in range(args.seeds):
            run_dir = args.runs / f"{robot}-{mount}-s{seed}"
            campaign = run(run_dir, "campaign.json", [*robot_keys, f"seed={seed}"])
            rollouts = pd.read_csv(run_dir / "rollouts.csv")
            figures = summary(rollouts)
            first, last = figures["feedback_first_30"], figures["feedback_last_30"]
            change = (last - first) / first if first else float("nan")
            first_falls = int(failed_mask(rollouts.sort_values("index").head(30)).sum())
            best = figures["best_cost"]
            held += bool(change <= -0.2 and best < default)
            walls.append(campaign["wall_time_s"])
            print(f"| {robot} | {mount} | {seed} | {default:.3f} | {best:.3f} | {first:.3f} -> "
                  f"{last:.3f} | {100 * change:+.0f} % | {figures['failed']} ({first_falls}) | "
                  f"{campaign['wall_time_s']:.0f} |", flush=True)
        totals.append((robot, mount, held, statistics.median(walls)))
    for robot, mount, held, wall in totals:
        print(f"{robot} {mount}: matching in {held} of {args.seeds} seeds; "
              f"median wall {wall:.0f} s")


if __name__ == "__main__":
    main()
