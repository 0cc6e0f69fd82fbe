"""The hardware path's figures, measured in the emulator (backend=hardware backend.bus=emulated):

1. the loop's tick period on the wall clock (backend.realtime=true): p50, p99, max, overruns;
2. the wall time of one step's work (fast mode, nothing to wait for);
3. the time from each injected fault to every motor off, over many rollouts.

    python plugins/morti-hardware/benchmarks/hardware_figures.py [--seconds 20] [--runs 20]

Prints a markdown table of each and writes them as JSON (``--out``).
"""

from __future__ import annotations

import argparse
import json
import re
import time
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from morti_hardware.options import FAULTS
from morti_lab import registry
from morti_lab.rollout import clear_cache, evaluate_with_trace, setup_for


def config(*overrides: str) -> dict:
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", ["task=rollout", "backend=hardware", "backend.bus=emulated",
                                 "task.write_trace=false", *overrides])
    return {k: v for k, v in OmegaConf.to_container(cfg, resolve=True).items() if k != "hydra"}


def loop_timing(seconds: float) -> dict:
    """One paper-optimum rollout on the wall clock; the loop's statistics. The watchdog's
    deadline limit is raised (``late_periods``), so a late tick is counted, not a stop."""
    half = seconds / 2
    plain = config("backend.realtime=true", "backend.late_periods=100",
                   f"rollout.entrainment_s={half}", f"rollout.evaluation_s={half}")
    result, _ = evaluate_with_trace(plain, {}, 0)
    stats = setup_for(plain).backend.statistics()
    clear_cache()
    stats.pop("injected_faults", None)
    stats.update(cost=result.cost, failed=result.failed, wall_s=result.wall_time_s)
    return stats


def step_work(seconds: float) -> dict:
    """The wall time of each step (bus transfers, safety, emulated physics; no waiting) in
    the emulator's fast mode: p50, p99, max (ms), against the 2 ms period."""
    half = seconds / 2
    plain = config(f"rollout.entrainment_s={half}", f"rollout.evaluation_s={half}")
    backend = setup_for(plain).backend
    step, times = backend.step, []

    def timed(command):
        start = time.perf_counter()
        obs = step(command)
        times.append(time.perf_counter() - start)
        return obs

    backend.step = timed
    result, _ = evaluate_with_trace(plain, {}, 0)
    clear_cache()
    work = np.array(times) * 1000.0
    return {"ticks": len(work), "step_p50_ms": float(np.percentile(work, 50)),
            "step_p99_ms": float(np.percentile(work, 99)), "step_max_ms": float(work.max()),
            "failed": result.failed}


def fault_to_off(runs: int) -> dict:
    """Per fault: the time from its onset to every motor off (ms), over ``runs`` rollouts."""
    table = {}
    for fault in FAULTS:
        times, reasons = [], set()
        for seed in range(runs):
            plain = config(f"backend.faults=[{fault}]", "backend.fault_rate=2",
                           "rollout.entrainment_s=3", "rollout.evaluation_s=3")
            result, _ = evaluate_with_trace(plain, {}, seed)
            report = setup_for(plain, seed).backend.statistics()["injected_faults"]
            clear_cache()
            if report and report[0]["motors_off_after_s"] is not None:
                times.append(1000.0 * report[0]["motors_off_after_s"])
                reasons.add(re.sub(r"\b(FL|FR|HL|HR)\b", "<leg>", re.sub(
                    r"[0-9.]+ (ms|s)", "# \\1", (result.failure_reason or "").removeprefix(
                        "fault: "))))
        values = np.array(times)
        table[fault] = {
            "rollouts": runs, "faulted": len(times),
            "median_ms": float(np.median(values)) if len(values) else None,
            "max_ms": float(values.max()) if len(values) else None,
            "detected_as": sorted(reasons),
        }
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="realtime rollout length")
    parser.add_argument("--runs", type=int, default=20, help="rollouts per fault")
    parser.add_argument("--out", type=Path, default=Path("outputs/hardware_figures.json"),
                        help="the JSON file of the figures (outputs/ is not versioned)")
    parser.add_argument("--parts", default="loop,work,faults", help="loop, work, faults")
    args = parser.parse_args()
    registry.load_plugins()
    figures = {}
    if "loop" in args.parts:
        figures["loop"] = print_loop(loop_timing(args.seconds))
    if "work" in args.parts:
        work = step_work(args.seconds)
        print(f"\nstep work (fast mode): p50 {work['step_p50_ms']:.3f} ms, p99 "
              f"{work['step_p99_ms']:.3f} ms, max {work['step_max_ms']:.3f} ms over "
              f"{work['ticks']} ticks")
        figures["work"] = work
    if "faults" in args.parts:
        figures["faults"] = print_faults(fault_to_off(args.runs))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(figures, indent=2) + "\n")


def print_loop(timing: dict) -> dict:
    print("| ticks | period | p50 | p99 | max | overruns | worst late |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    print(f"| {timing['ticks']} | {timing['period_ms']:.3f} ms | {timing['tick_p50_ms']:.3f} ms | "
          f"{timing['tick_p99_ms']:.3f} ms | {timing['tick_max_ms']:.3f} ms | "
          f"{timing['overruns']} | {timing['worst_late_ms']:.3f} ms |")
    return timing


def print_faults(faults: dict) -> dict:
    print("\n| fault | rollouts with it | median to motors off | max | detected as |")
    print("| --- | ---: | ---: | ---: | --- |")
    for fault, row in faults.items():
        median = "-" if row["median_ms"] is None else f"{row['median_ms']:.1f} ms"
        worst = "-" if row["max_ms"] is None else f"{row['max_ms']:.1f} ms"
        print(f"| {fault} | {row['faulted']}/{row['rollouts']} | {median} | {worst} | "
              f"{'; '.join(row['detected_as'])} |")
    return faults


if __name__ == "__main__":
    main()
