"""hydra-optuna-sweeper's custom-search-space example: z is searched near x, and w is added.

``configure`` (named by ``hydra.sweeper.custom_search_space``) adds parameters to each trial with
Optuna's ``trial.suggest_*``, here depending on the value the optimiser chose for x. Run:
``python example/custom_search_space.py -m``.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig
from optuna.trial import Trial


@hydra.main(version_base="1.3", config_path="conf", config_name="custom_search_space")
def multi_dimensional_sphere(cfg: DictConfig) -> float:
    return cfg.w**2 + cfg.x**2 + cfg.y**2 + cfg.z**2


def configure(cfg: DictConfig, trial: Trial) -> None:
    """z within ``max_z_difference_from_x`` of x; w (not in the config, hence ``+w``) in [0, 1]."""
    x = trial.params["x"]
    trial.suggest_float("z", x - cfg.max_z_difference_from_x, x + cfg.max_z_difference_from_x)
    trial.suggest_float("+w", 0.0, 1.0)


if __name__ == "__main__":
    multi_dimensional_sphere()
