"""Sweeps of the example apps through ``hydra/sweeper=morti``: in a subprocess into a sweep
directory, or in this process with a task function of the test's choosing (as Hydra's own
``hydra.test_utils`` do, without deleting the sweep directory afterwards)."""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import optuna
from hydra._internal.hydra import Hydra
from hydra.core.global_hydra import GlobalHydra
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

PLUGIN_ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = PLUGIN_ROOT / "example"
TESTS = Path(__file__).resolve().parent


class KillAtJob(Callback):
    """Kills its own process with SIGKILL when Hydra starts job ``job``: a sweep stopped with
    trials in flight (``+hydra.callbacks.kill._target_=sweep_runner.KillAtJob``)."""

    def __init__(self, job: int) -> None:
        self.job = job

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        if config.hydra.job.num == self.job:
            os.kill(os.getpid(), signal.SIGKILL)


def run_app(app: str, sweep_dir: Path, *overrides: str) -> subprocess.CompletedProcess[str]:
    """``python example/<app>.py -m hydra.sweep.dir=<sweep_dir> <overrides>``."""
    path = os.pathsep.join([str(PLUGIN_ROOT), str(TESTS), os.environ.get("PYTHONPATH", "")])
    return subprocess.run(
        [
            sys.executable,
            str(EXAMPLES / f"{app}.py"),
            "-m",
            f"hydra.sweep.dir={sweep_dir}",
            *overrides,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": path},
    )


def sweep_in_process(
    app: str, sweep_dir: Path, task_function: Callable[[DictConfig], Any], *overrides: str
) -> Any:
    """A multirun of ``example/conf/<app>.yaml`` in this process; what the sweeper returned."""
    hydra = Hydra.create_main_hydra_file_or_module(
        calling_file=str(EXAMPLES / f"{app}.py"),
        calling_module=None,
        config_path="conf",
        job_name=app,
    )
    try:
        return hydra.multirun(
            config_name=app,
            task_function=task_function,
            overrides=[*overrides, f"hydra.sweep.dir={sweep_dir}"],
            with_log_configuration=False,
        )
    finally:
        GlobalHydra().clear()


def example(app: str) -> ModuleType:
    """The example app's module (its task function is callable with a config)."""
    spec = importlib.util.spec_from_file_location(f"example_{app}", EXAMPLES / f"{app}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def results(sweep_dir: Path) -> DictConfig:
    loaded = OmegaConf.load(sweep_dir / "optimization_results.yaml")
    assert isinstance(loaded, DictConfig)
    return loaded


def load_study(storage: str, study_name: str) -> optuna.Study:
    return optuna.load_study(storage=storage, study_name=study_name)


def job_dirs(sweep_dir: Path) -> list[int]:
    """The job numbers that have an output directory in ``sweep_dir``."""
    return sorted(int(p.name) for p in sweep_dir.iterdir() if p.name.isdigit())
