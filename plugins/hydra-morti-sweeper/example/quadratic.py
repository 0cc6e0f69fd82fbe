"""A Hydra app whose value the morti sweeper minimises: (x - 2)^2 + (y + 1)^2, plus 1 for `shift`.

Run: ``python example/quadratic.py -m`` (space and sweeper in ``conf/config.yaml``), or choose
another optimiser: ``python example/quadratic.py -m hydra.sweeper.optimizer=skopt_gp``.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def quadratic(cfg: DictConfig) -> float:
    return (cfg.x - 2.0) ** 2 + (cfg.y + 1.0) ** 2 + (1.0 if cfg.shift else 0.0)


if __name__ == "__main__":
    quadratic()
