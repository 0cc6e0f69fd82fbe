"""The robot's computer runs the backend with the core alone: the drivers, the safety layer and
the registration import without a simulator, an optimiser, pandas or plotting."""

from __future__ import annotations

import subprocess
import sys

CHECK = """
import importlib.abc, sys
HEAVY = ("mujoco", "pybullet", "skopt", "optuna", "cmaes", "matplotlib", "ray", "pandas", "torch")
class Refuse(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in HEAVY:
            raise ImportError(f"refused: {name}")
sys.meta_path.insert(0, Refuse())
from morti_hardware import backend, devices, frames, options, plugin, safety, task_options
plugin.register()
from hydra.core.config_store import ConfigStore
print(ConfigStore.instance().load("backend/hardware.yaml").node["bus"])
print(sorted(m for m in sys.modules if m.split(".")[0] in HEAVY))
"""


def test_the_backend_needs_no_simulator_optimiser_or_plotting():
    result = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["spi", "[]"]
