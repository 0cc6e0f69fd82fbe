"""hydra-optuna-sweeper's own example apps and its test's expectations, through
``hydra/sweeper=morti``: the same keys (direction as a string or a list, storage, study_name,
n_jobs, max_failure_rate, params, custom_search_space) meaning the same thing."""

from __future__ import annotations

from pathlib import Path

import optuna
import pytest
from hydra_plugins.morti_sweeper._impl import MortiSweeperImpl, study_sampler
from omegaconf import DictConfig
from optuna.trial import TrialState
from sweep_runner import example, job_dirs, load_study, results, run_app, sweep_in_process

from morti_lab.config import ConfigError

SPHERE = example("sphere").sphere


def sweeper(**options: object) -> MortiSweeperImpl:
    defaults: dict[str, object] = {
        "optimizer": "random",
        "optimizer_options": {},
        "n_trials": 4,
        "n_jobs": 1,
        "batch_size": None,
        "seed": 0,
        "initial_random": 2,
        "direction": "minimize",
        "storage": None,
        "study_name": None,
        "max_failure_rate": 0.0,
        "params": None,
        "custom_search_space": None,
    }
    return MortiSweeperImpl(**{**defaults, **options})  # type: ignore[arg-type]


@pytest.mark.slow
def test_launch_jobs_in_process(tmp_path: Path) -> None:
    """8 trials in batches of 3 (hydra-optuna-sweeper's test_launch_jobs), each in the study."""
    storage = f"sqlite:///{tmp_path / 'sphere.db'}"
    returns = sweep_in_process(
        "sphere",
        tmp_path / "sweep",
        SPHERE,
        "hydra.sweeper.n_trials=8",
        "hydra.sweeper.n_jobs=3",
        f"hydra.sweeper.storage={storage}",
    )
    trials = load_study(storage, "sphere").trials
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 8
    assert [t.user_attrs["morti:job"] for t in trials] == list(range(8))
    assert all(t.value == t.params["x"] ** 2 + t.params["y"] ** 2 for t in trials)
    assert returns == [t.value for t in trials]
    assert job_dirs(tmp_path / "sweep") == list(range(8))


@pytest.mark.slow
@pytest.mark.parametrize("with_commandline", [True, False])
def test_optuna_example(with_commandline: bool, tmp_path: Path) -> None:
    storage = f"sqlite:///{tmp_path / 'test.db'}"
    study_name = "test-optuna-example"
    overrides = [
        "hydra.job.chdir=True",
        "hydra.sweeper.n_trials=20",
        "hydra.sweeper.n_jobs=1",
        f"hydra.sweeper.storage={storage}",
        f"hydra.sweeper.study_name={study_name}",
        "hydra.sweeper.optimizer=tpe",
        "hydra.sweeper.seed=123",
        "~z",
    ]
    if with_commandline:
        overrides += ["x=choice(0, 1, 2)", "y=0"]
    run = run_app("sphere", tmp_path / "sweep", *overrides)
    assert run.returncode == 0, run.stderr
    returns = results(tmp_path / "sweep")
    best_trial = load_study(storage, study_name).best_trial
    assert returns.name == "morti"
    assert returns.best_params.x == best_trial.params["x"]
    if with_commandline:
        assert "y" not in returns.best_params and "y" not in best_trial.params
        assert best_trial.user_attrs["y"] == "0"  # fixed parameters are user attributes
    else:
        assert returns.best_params.y == best_trial.params["y"]
    assert returns.best_value == best_trial.value
    assert returns.best_value <= 2.27  # hydra-optuna-sweeper's threshold for TPE


def _dominates(x: DictConfig, y: DictConfig) -> bool:
    return all(a <= b for a, b in zip(x["values"], y["values"], strict=True)) and any(
        a < b for a, b in zip(x["values"], y["values"], strict=True)
    )


@pytest.mark.slow
@pytest.mark.parametrize(("with_commandline", "optimizer"), [(True, "random"), (False, "nsga2")])
def test_multi_objective_example(with_commandline: bool, optimizer: str, tmp_path: Path) -> None:
    overrides = [
        "hydra.job.chdir=True",
        "hydra.sweeper.n_trials=20",
        "hydra.sweeper.n_jobs=1",
        f"hydra.sweeper.optimizer={optimizer}",
        "hydra.sweeper.seed=123",
    ]
    if with_commandline:
        overrides += ["x=range(0, 5)", "y=range(0, 3)"]
    run = run_app("multi_objective", tmp_path, *overrides)
    assert run.returncode == 0, run.stderr
    returns = results(tmp_path)
    assert returns.name == "morti" and returns.optimizer == optimizer and returns.n_trials == 20
    front = returns.best_trials
    assert front and len({t.job for t in front}) == len(front)
    for trial in front:
        x, y = trial.params.x, trial.params.y
        assert trial["values"] == [4 * x**2 + 4 * y**2, (x - 5) ** 2 + (y - 5) ** 2]
        assert {x % 1, y % 1} <= ({0} if with_commandline else {0, 0.5})
        assert not any(_dominates(other, trial) for other in front)


def test_a_single_objective_optimizer_refuses_several_directions() -> None:
    with pytest.raises(ValueError, match="optimizer=skopt_gp: is single-objective; with 2") as e:
        sweeper(optimizer="skopt_gp", direction=["minimize", "maximize"])
    assert "\n" not in str(e.value)
    several = sweeper(optimizer="tpe", direction=["minimize", "maximize"])
    assert several.in_study and isinstance(several.sampler(0), optuna.samplers.TPESampler)
    with pytest.raises(ValueError, match="direction=sideways"):
        sweeper(direction="sideways")


def test_nsga2_options_are_checked() -> None:
    sampler = study_sampler("nsga2", {"population_size": 10}, 2)(0)
    assert isinstance(sampler, optuna.samplers.NSGAIISampler)
    with pytest.raises(ConfigError, match="hydra.sweeper.optimizer_options.populaton_size"):
        study_sampler("nsga2", {"populaton_size": 10}, 2)
    with pytest.raises(ConfigError, match="population_size=1: must lie in"):
        study_sampler("nsga2", {"population_size": 1}, 2)


def test_batch_size_is_the_old_name_of_n_jobs() -> None:
    assert sweeper(batch_size=3).n_jobs == 3
    assert sweeper(n_jobs=4).n_jobs == 4
    with pytest.raises(ValueError, match="batch_size=3: the former name of n_jobs, here 2"):
        sweeper(n_jobs=2, batch_size=3)


@pytest.mark.slow
def test_custom_search_space_example(tmp_path: Path) -> None:
    storage = f"sqlite:///{tmp_path / 'custom.db'}"
    run = run_app(
        "custom_search_space",
        tmp_path / "sweep",
        "hydra.job.chdir=True",
        "hydra.sweeper.n_trials=20",
        "max_z_difference_from_x=0.3",
        f"hydra.sweeper.storage={storage}",
    )
    assert run.returncode == 0, run.stderr
    returns = results(tmp_path / "sweep")
    assert abs(returns.best_params.x - returns.best_params.z) <= 0.3
    assert 0 <= returns.best_params["+w"] <= 1
    trials = load_study(storage, "custom-search-space").trials
    assert len(trials) == 20
    assert all(abs(t.params["x"] - t.params["z"]) <= 0.3 for t in trials)
    assert all(t.value == pytest.approx(sum(v * v for v in t.params.values())) for t in trials)


@pytest.mark.slow
@pytest.mark.parametrize("max_failure_rate", [0.5, 1.0])
def test_failure_rate(max_failure_rate: float, tmp_path: Path) -> None:
    run = run_app(
        "sphere",
        tmp_path,
        "hydra.sweeper.n_trials=6",
        "hydra.sweeper.n_jobs=2",
        "hydra.sweeper.optimizer=random",
        f"hydra.sweeper.max_failure_rate={max_failure_rate}",
        "error=true",
    )
    error_string = "RuntimeError: cfg.error is True"
    if max_failure_rate < 1.0:
        assert run.returncode != 0 and error_string in run.stderr
        assert job_dirs(tmp_path) == [0, 1]
    else:
        assert run.returncode == 0 and error_string not in run.stderr
        assert results(tmp_path).best_value is None and job_dirs(tmp_path) == list(range(6))
