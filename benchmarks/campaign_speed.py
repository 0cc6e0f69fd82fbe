"""The default campaign's speed: ``morti-lab`` run with ``executor=serial`` and with
``executor=process executor.workers=2``, each as its own command.

For each it prints the command's wall time, the campaign's own wall time,
``optimizer_overhead_s`` and ``optimizer_cpu_s`` (campaign.json), the CPU seconds of the
command and its children, the rollouts' summed wall time, and the workers' idle share (from
the journal's ``started_at`` and ``wall_time_s``: 0 when no worker ever waited) with the mean
and longest pause between two rollouts of one worker, the failed rollouts and the simulated
seconds of all rollouts. Then the ratio serial / process of the campaigns' wall times, and of
their simulated seconds per wall second (a serial and a two-worker campaign of one seed
propose different points, so their rollouts differ in number of falls and length). Extra
arguments are Hydra overrides given to both runs (``task.rollouts=40``).

    python benchmarks/campaign_speed.py
    python benchmarks/campaign_speed.py --only process      # the default campaign alone
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from morti_lab.results.journal import read_rows
from morti_lab.results.utilisation import utilisation

EXECUTORS = {
    "serial": ["executor=serial"],
    "process": ["executor=process", "executor.workers=2"],
}


def run(name: str, overrides: list[str], root: Path) -> dict[str, float]:
    """Run one campaign as a command; its figures."""
    run_dir = root / name
    command = [
        str(Path(sys.executable).with_name("morti-lab")),
        *EXECUTORS[name],
        *overrides,
        f"hydra.run.dir={run_dir}",
    ]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    summary = json.loads((run_dir / "campaign.json").read_text())
    rows = read_rows(run_dir / "rollouts.csv")
    use = utilisation(rows, summary["workers"])
    config = yaml.safe_load((run_dir / "campaign_config.yaml").read_text())
    full_s = config["rollout"]["entrainment_s"] + config["rollout"]["evaluation_s"]
    stops = config["rollout"]["stop_at_fall"]
    simulated = sum(r["fell_at_s"] if stops and r["fell_at_s"] is not None else full_s
                    for r in rows)
    return {
        "command_s": wall,
        "campaign_s": summary["wall_time_s"],
        "optimizer_s": summary["optimizer_overhead_s"],
        "optimizer_cpu_s": summary.get("optimizer_cpu_s", float("nan")),
        "cpu_s": cpu,
        "rollouts_s": use.busy_s,
        "idle_share": use.idle_share,
        "gap_mean_s": use.gap_mean_s,
        "gap_max_s": use.gap_max_s,
        "best_cost": summary["best_cost"],
        "failed": summary["n_failed"],
        "simulated_s": simulated,
        "rollouts": summary["n_rollouts"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(EXECUTORS), help="run one executor only")
    parser.add_argument("--keep", type=Path, help="keep the run directories under this folder")
    args, overrides = parser.parse_known_args()
    names = [args.only] if args.only else ["serial", "process"]
    print(
        f"morti-lab {' '.join(overrides)}; load average {os.getloadavg()[0]:.1f} "
        f"on {os.cpu_count()} CPUs",
        flush=True,
    )
    with tempfile.TemporaryDirectory() as temporary:
        root = args.keep or Path(temporary)
        figures = {}
        for name in names:
            f = figures[name] = run(name, overrides, root)
            print(
                f"  {' '.join(EXECUTORS[name])}: {f['command_s']:.1f} s command, "
                f"{f['campaign_s']:.1f} s campaign, optimizer_overhead_s {f['optimizer_s']:.2f} "
                f"({f['optimizer_cpu_s']:.2f} s CPU), "
                f"{f['cpu_s']:.1f} s CPU, rollouts {f['rollouts_s']:.1f} s summed; "
                f"workers idle {100 * f['idle_share']:.1f}% (pause between rollouts mean "
                f"{1000 * f['gap_mean_s']:.0f} ms, max {1000 * f['gap_max_s']:.0f} ms); "
                f"best cost {f['best_cost']:.3f} of {f['rollouts']} rollouts "
                f"({f['failed']} failed, {f['simulated_s']:.0f} s simulated: "
                f"{f['simulated_s'] / f['campaign_s']:.0f} simulated s per campaign s)",
                flush=True,
            )
    if len(figures) == 2:
        ratio = figures["serial"]["campaign_s"] / figures["process"]["campaign_s"]
        print(f"process with 2 workers / serial: {ratio:.2f}x the speed (campaign wall times)")
        rates = [figures[n]["simulated_s"] / figures[n]["campaign_s"]
                 for n in ("process", "serial")]
        print(f"  in simulated seconds per campaign second (the two campaigns propose different "
              f"points): {rates[0] / rates[1]:.2f}x")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
