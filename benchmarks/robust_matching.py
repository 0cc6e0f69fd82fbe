"""Robust matching on the hardware twin (docs/sim2real.md): the best gait of a campaign over the
rig's draws (``robot=morti_rig robot.randomize.*``) against the best gait of the ideal campaign
(``morti-lab``), each rolled out on draws of the twin that no campaign saw (another seed).

Per campaign: its best cost as the campaign measured it (the ideal model; the mean over the
campaign's draws), the mean cost over the unseen draws, what the gait loses there (in %), its
first fall among those draws (a replay ends there), the campaign's wall time, and whether its
best lies on a face of the search box. The campaigns run in turn, so their wall times pair.

Runs go to ``--runs <folder>/<name>``; a run that finished is read, not repeated. Extra
arguments are Hydra overrides given to both campaigns.

    python benchmarks/robust_matching.py --runs runs/robust
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
from pathlib import Path

import yaml
from robot_campaigns import run


def on_a_face(params: dict[str, float], space: dict[str, list[float]]) -> list[str]:
    """The parameters of ``params`` within 1 % of the box's width from a bound."""
    faces = []
    for name, (low, high) in space.items():
        margin = 0.01 * (high - low)
        if name in params and not low + margin < params[name] < high - margin:
            faces.append(f"{name}={params[name]:.3g}")
    return faces


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, required=True, help="folder of the run directories")
    parser.add_argument("--spread", type=float, default=0.2, help="robot.randomize.spread")
    parser.add_argument("--draws", type=int, default=2, help="the campaign's draws per rollout")
    parser.add_argument("--unseen-draws", type=int, default=10, help="draws of the replay")
    parser.add_argument("--unseen-seed", type=int, default=100, help="the replay's seed")
    args, overrides = parser.parse_known_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs", flush=True)
    twin = ["robot=morti_rig", f"robot.randomize.spread={args.spread}"]
    campaigns = {
        "ideal (morti-lab)": overrides,
        f"randomised ({args.draws} draws)": [*twin, f"robot.randomize.draws={args.draws}",
                                               *overrides],
    }
    print("| campaign | best cost (its own) | unseen draws: mean ± sd | loss | falls | wall s | "
          "best on a face of the box |")
    print("|---|---|---|---|---|---|---|")
    for index, (name, keys) in enumerate(campaigns.items()):
        run_dir = args.runs / f"campaign{index}"
        campaign = run(run_dir, "campaign.json", keys)
        best_file = run_dir / "best_params.yaml"
        replay = run(args.runs / f"unseen{index}", "result.json", [
            "task=rollout", *twin, f"robot.randomize.draws={args.unseen_draws}",
            f"seed={args.unseen_seed}", f"task.params_file={best_file}"])
        draws = replay["extra"]["draw_costs"]
        falls = f"fell at draw {replay['extra']['draw']}" if replay["failed"] else "none"
        unseen = f"{replay['cost']:.3f}" if replay["failed"] else (
            f"{statistics.mean(draws):.3f} ± {statistics.stdev(draws):.3f}")
        loss = 100.0 * (replay["cost"] - campaign["best_cost"]) / campaign["best_cost"]
        stored = yaml.safe_load((run_dir / "campaign_config.yaml").read_text())
        faces = on_a_face(yaml.safe_load(best_file.read_text()), stored["task"]["space"])
        print(f"| {name} | {campaign['best_cost']:.3f} | {unseen} | {loss:+.0f} % | {falls} | "
              f"{campaign['wall_time_s']:.0f} | {', '.join(faces) or 'none (inside)'} |",
              flush=True)
    print("\nbest parameters:")
    for index, name in enumerate(campaigns):
        best = yaml.safe_load((args.runs / f"campaign{index}" / "best_params.yaml").read_text())
        print(f"  {name}: {json.dumps(best)}")


if __name__ == "__main__":
    main()
