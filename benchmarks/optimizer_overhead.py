"""Optimiser overhead apart from the rollouts: the campaign protocol on a cheap 6-D function.

Runs ``--budget`` evaluations (``--initial`` random first) of the Hartmann 6-D function mapped
into the Table S6 box, one ask/tell at a time as gp_minimize does, for each optimiser config
and seed, and prints the time spent inside ask/tell and the best cost. Configs are files of
conf/optimizer (``skopt_gp`` = the tuned settings, ``skopt_gp_faithful`` = gp_minimize's) with
optional ``key=value`` overrides: ``skopt_gp:n_points=500``.

    python benchmarks/optimizer_overhead.py skopt_gp_faithful skopt_gp --seeds 5
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

import yaml
from hartmann import HARTMANN6_MINIMUM, hartmann6

from morti_lab import registry
from morti_lab.config import build, compose_option
from morti_lab.optimizers import SearchSpace
from morti_lab.tasks.campaign import CampaignOptions


def load_options(spec: str) -> tuple[str, dict]:
    """(plugin name, options) of ``file[:key=value,...]`` in conf/optimizer, composed as Hydra
    composes the preset (a preset may build on another through its defaults list)."""
    file, _, overrides = spec.partition(":")
    options = compose_option("optimizer", file)
    if options is None:
        raise SystemExit(f"optimizer_overhead.py: no preset conf/optimizer/{file}.yaml")
    for item in filter(None, overrides.split(",")):
        key, _, value = item.partition("=")
        options[key] = yaml.safe_load(value)
    return options.pop("name"), options


def run(spec: str, seed: int, budget: int, initial: int) -> tuple[float, float, float]:
    """(ask/tell wall seconds, their CPU seconds, best cost) of one sequential campaign."""
    name, values = load_options(spec)
    plugin = registry.get("optimizer", name)
    space = SearchSpace.from_config(CampaignOptions().space)
    optimizer = plugin.factory(build(plugin.schema, values, "optimizer"), space, seed, initial)
    best = float("inf")
    for _ in range(budget):
        point = optimizer.ask(1)[0]
        cost = hartmann6(space, point)
        best = min(best, cost)
        optimizer.tell([point], [cost])
    return optimizer.overhead_s, optimizer.overhead_cpu_s, best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "configs", nargs="+", help="conf/optimizer files, with :key=value overrides"
    )
    parser.add_argument("--seeds", default="5", help="a count n (seeds 0..n-1) or a list: 0,3 / 1,")
    parser.add_argument("--budget", type=int, default=150, help="evaluations per campaign")
    parser.add_argument("--initial", type=int, default=15, help="random evaluations first")
    args = parser.parse_args()
    if "," in args.seeds:
        seeds = [int(s) for s in args.seeds.split(",") if s]
    else:
        seeds = list(range(int(args.seeds)))
    print(
        f"Hartmann 6-D in the Table S6 box (minimum {HARTMANN6_MINIMUM}), "
        f"{args.budget} evaluations, {args.initial} random first, seeds {list(seeds)}; "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"
    )
    for spec in args.configs:
        runs = []
        for seed in seeds:
            try:
                runs.append(run(spec, seed, args.budget, args.initial))
            except ValueError as error:  # e.g. log1p told Hartmann's negative values
                raise SystemExit(f"optimizer_overhead.py: {spec}: {error}") from None
            wall, cpu, best = runs[-1]
            line = f"  {spec} seed {seed}: overhead {wall:.1f} s wall, {cpu:.1f} s CPU"
            print(f"{line}, best {best:.3f}", file=sys.stderr, flush=True)
        walls, cpus, bests = zip(*runs, strict=True)
        print(
            f"{spec}: overhead mean {statistics.mean(walls):.1f} s wall "
            f"(min {min(walls):.1f}, max {max(walls):.1f}), {statistics.mean(cpus):.1f} s CPU; "
            f"best cost median {statistics.median(bests):.3f} "
            f"[{', '.join(f'{b:.3f}' for b in bests)}]",
            flush=True,
        )


if __name__ == "__main__":
    main()
