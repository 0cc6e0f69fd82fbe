"""A Hydra app for sweep tests: returns (x - 2)^2 and writes it to result.json; x=-99 raises."""

from __future__ import annotations

import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def toy(cfg: DictConfig) -> float:
    if cfg.x == -99:
        raise RuntimeError("x=-99 is the failing job")
    cost = (float(cfg.x) - 2.0) ** 2
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    (run_dir / "result.json").write_text(json.dumps({"cost": cost, "x": float(cfg.x)}))
    return cost


if __name__ == "__main__":
    toy()
