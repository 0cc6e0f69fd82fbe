"""hydra-optuna-sweeper's multi-objective example (Binh and Korn): two values, both minimised.

Run: ``python example/multi_objective.py -m``; the Pareto front is ``best_trials`` in
``optimization_results.yaml`` at the sweep root.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig


@hydra.main(version_base="1.3", config_path="conf", config_name="multi_objective")
def binh_and_korn(cfg: DictConfig) -> tuple[float, float]:
    x, y = cfg.x, cfg.y
    return 4 * x**2 + 4 * y**2, (x - 5) ** 2 + (y - 5) ** 2


if __name__ == "__main__":
    binh_and_korn()
