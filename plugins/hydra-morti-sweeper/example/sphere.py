"""hydra-optuna-sweeper's example app, x^2 + y^2, driven by the morti sweeper.

Run: ``python example/sphere.py -m`` (space and sweeper in ``conf/sphere.yaml``); resumable with
``hydra.sweeper.storage=sqlite:///sphere.db``: run it again with a larger
``hydra.sweeper.n_trials`` and it goes on. ``error=true`` makes every job fail.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig


@hydra.main(version_base="1.3", config_path="conf", config_name="sphere")
def sphere(cfg: DictConfig) -> float:
    if cfg.get("error", False):
        raise RuntimeError("cfg.error is True")
    return cfg.x**2 + cfg.y**2


if __name__ == "__main__":
    sphere()
