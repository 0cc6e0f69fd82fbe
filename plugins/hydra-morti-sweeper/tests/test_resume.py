"""A sweep with a storage is resumable: run again with the same storage and study, it goes on
toward n_trials as a total, job numbers and output directories continue, trials that were
running when it stopped are proposed anew, and a changed search space or direction is refused."""

from __future__ import annotations

import re
import signal
from pathlib import Path

import pytest
from omegaconf import DictConfig, OmegaConf
from optuna.trial import TrialState
from sweep_runner import example, job_dirs, load_study, results, run_app, sweep_in_process

SPHERE = example("sphere").sphere


def overrides_of(sweep_dir: Path, job: int) -> list[str]:
    return list(OmegaConf.load(sweep_dir / str(job) / ".hydra" / "overrides.yaml"))


@pytest.mark.slow
def test_a_resumed_sweep_goes_on_toward_n_trials(tmp_path: Path) -> None:
    """8 done and n_trials=12 runs 4 more, in new job directories, at new points."""
    sweep_dir, storage = tmp_path / "sweep", f"sqlite:///{tmp_path / 'sphere.db'}"
    common = ["hydra.sweeper.optimizer=random", f"hydra.sweeper.storage={storage}"]
    first = run_app("sphere", sweep_dir, *common, "hydra.sweeper.n_trials=8")
    assert first.returncode == 0, first.stderr
    before = {job: overrides_of(sweep_dir, job) for job in range(8)}
    again = run_app("sphere", sweep_dir, *common, "hydra.sweeper.n_trials=12")
    assert again.returncode == 0, again.stderr
    assert "8 of 12 trials done" in again.stdout
    assert job_dirs(sweep_dir) == list(range(12))
    assert {job: overrides_of(sweep_dir, job) for job in range(8)} == before
    trials = load_study(storage, "sphere").trials
    assert [t.user_attrs["morti:job"] for t in trials] == list(range(12))
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 12
    new = [overrides_of(sweep_dir, job) for job in range(8, 12)]
    assert new != [before[job] for job in range(4)]  # a new seed: not the first run's points
    returns = results(sweep_dir)
    assert returns.n_trials == 12 and returns.best_value == min(t.value for t in trials)
    done = run_app("sphere", sweep_dir, *common, "hydra.sweeper.n_trials=12")
    assert done.returncode == 0, done.stderr
    assert (
        job_dirs(sweep_dir) == list(range(12)) and len(load_study(storage, "sphere").trials) == 12
    )


def interrupted_at(job: int):
    """The sphere, stopped (as by Ctrl-C) when Hydra starts job ``job``."""

    def task(cfg: DictConfig) -> float:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.get().job.num == job:
            raise KeyboardInterrupt
        return SPHERE(cfg)

    return task


@pytest.mark.parametrize("optimizer", ["skopt_gp", "nsga2"])
@pytest.mark.slow
def test_trials_running_when_the_sweep_stopped_are_proposed_anew(
    optimizer: str, tmp_path: Path
) -> None:
    """Stopped (Ctrl-C) while job 3 starts; resumed with batches of 3: the GP is rebuilt from
    the 2 completed trials (NSGA-II reads the study), jobs 2 and 3 run anew as jobs 4 and 5."""
    sweep_dir, storage = tmp_path / "sweep", f"sqlite:///{tmp_path / 'sphere.db'}"
    options = ["+hydra.sweeper.optimizer_options.n_points=200"] if optimizer == "skopt_gp" else []
    common = [
        *options,
        "hydra.sweeper.initial_random=2",
        f"hydra.sweeper.optimizer={optimizer}",
        f"hydra.sweeper.storage={storage}",
        "hydra.sweeper.n_jobs=2",
        "hydra.sweeper.n_trials=6",
    ]
    with pytest.raises(KeyboardInterrupt):
        sweep_in_process("sphere", sweep_dir, interrupted_at(3), *common)
    stopped = load_study(storage, "sphere").trials
    assert [t.state for t in stopped] == [TrialState.COMPLETE] * 2 + [TrialState.RUNNING] * 2
    sweep_in_process("sphere", sweep_dir, SPHERE, *common, "hydra.sweeper.n_jobs=3")
    trials = load_study(storage, "sphere").trials
    assert [t.user_attrs["morti:job"] for t in trials] == list(range(8))
    interrupted = [t.user_attrs.get("morti:interrupted", False) for t in trials]
    assert interrupted == [False] * 2 + [True] * 2 + [False] * 4
    assert [t.state for t in trials[2:4]] == [TrialState.FAIL] * 2
    assert [t.params for t in trials[4:6]] == [t.params for t in trials[2:4]]
    assert sum(t.state == TrialState.COMPLETE for t in trials) == 6
    assert results(sweep_dir).n_trials == 6
    assert job_dirs(sweep_dir) == list(range(8))


@pytest.mark.slow
def test_a_killed_sweep_resumes_with_its_trials_in_flight_proposed_anew(tmp_path: Path) -> None:
    """SIGKILL while job 3 of a batch of 2 starts: jobs 2 and 3 are in flight; run again, they
    are run anew as jobs 4 and 5, and the study reaches n_trials completed trials."""
    sweep_dir, storage = tmp_path / "sweep", f"sqlite:///{tmp_path / 'sphere.db'}"
    common = [
        "hydra.sweeper.optimizer=random",
        f"hydra.sweeper.storage={storage}",
        "hydra.sweeper.n_jobs=2",
        "hydra.sweeper.n_trials=6",
    ]
    killed = run_app(
        "sphere",
        sweep_dir,
        *common,
        "+hydra.callbacks.kill._target_=sweep_runner.KillAtJob",
        "+hydra.callbacks.kill.job=3",
    )
    assert killed.returncode == -signal.SIGKILL
    running = load_study(storage, "sphere").get_trials(states=(TrialState.RUNNING,))
    assert [t.user_attrs["morti:job"] for t in running] == [2, 3]
    again = run_app("sphere", sweep_dir, *common)
    assert again.returncode == 0, again.stderr
    trials = load_study(storage, "sphere").trials
    assert [t.params for t in trials[4:6]] == [t.params for t in running]
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 2 + [TrialState.FAIL] * 2 + [
        TrialState.COMPLETE
    ] * 4
    assert results(sweep_dir).n_trials == 6 and job_dirs(sweep_dir) == list(range(8))


@pytest.mark.parametrize(
    ("changed", "message"),
    [
        (
            ["x=interval(-1, 1)"],
            "search space differs from study 'sphere': x was choice(-5.5, -5.0, ",
        ),
        (
            ["+w=choice(1, 2)"],
            "search space differs from study 'sphere': +w was not swept, now choice(1, 2)",
        ),
        (
            ["hydra.sweeper.direction=maximize"],
            "hydra.sweeper.direction=maximize differs from study 'sphere', made with minimize",
        ),
        (
            ["hydra.sweeper.direction=[minimize,minimize]", "hydra.sweeper.optimizer=nsga2"],
            "hydra.sweeper.direction=[minimize, minimize] differs from study 'sphere', made "
            "with minimize",
        ),
    ],
)
@pytest.mark.slow
def test_a_changed_search_space_or_direction_is_refused(
    changed: list[str], message: str, tmp_path: Path
) -> None:
    storage = f"sqlite:///{tmp_path / 'sphere.db'}"
    common = ["hydra.sweeper.optimizer=random", f"hydra.sweeper.storage={storage}"]
    sweep_in_process("sphere", tmp_path / "a", SPHERE, *common, "hydra.sweeper.n_trials=2")
    with pytest.raises(ValueError, match=re.escape(message)) as refused:
        sweep_in_process(
            "sphere", tmp_path / "b", SPHERE, *common, "hydra.sweeper.n_trials=4", *changed
        )
    assert "\n" not in str(refused.value)
    assert len(load_study(storage, "sphere").trials) == 2 and not (tmp_path / "b").exists()


@pytest.mark.slow
def test_the_same_space_written_otherwise_resumes(tmp_path: Path) -> None:
    storage = f"sqlite:///{tmp_path / 'sphere.db'}"
    common = ["hydra.sweeper.optimizer=random", f"hydra.sweeper.storage={storage}"]
    sweep_in_process(
        "sphere", tmp_path, SPHERE, *common, "hydra.sweeper.n_trials=2", "x=interval(-2, 2)"
    )
    sweep_in_process(
        "sphere", tmp_path, SPHERE, *common, "hydra.sweeper.n_trials=3", "x=interval(-2.0,2.0)"
    )
    assert job_dirs(tmp_path) == [0, 1, 2]


def test_a_study_remembers_its_space_and_refuses_another_or_foreign_trials() -> None:
    import optuna
    from hydra_plugins.morti_sweeper._study import check_resumable

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    space = {"x": "interval(-2.0, 2.0)"}
    study = optuna.create_study(study_name="sphere")
    check_resumable(study, ["minimize"], space)  # a new study stores its space
    check_resumable(study, ["minimize"], dict(space))  # the same space resumes
    with pytest.raises(ValueError, match=re.escape(
            "search space differs from study 'sphere': x was interval(-2.0, 2.0), now "
            "interval(-3.0, 2.0)")):
        check_resumable(study, ["minimize"], {"x": "interval(-3.0, 2.0)"})
    with pytest.raises(ValueError, match=re.escape(
            "search space differs from study 'sphere': y was not swept, now choice(1, 2)")):
        check_resumable(study, ["minimize"], {**space, "y": "choice(1, 2)"})
    with pytest.raises(ValueError, match=re.escape(
            "hydra.sweeper.direction=maximize differs from study 'sphere', made with minimize")):
        check_resumable(study, ["maximize"], space)
    foreign = optuna.create_study(study_name="other")
    foreign.optimize(lambda trial: trial.suggest_float("x", -1, 1), n_trials=1)
    with pytest.raises(ValueError, match="holds 1 trials that hydra/sweeper=morti did not make"):
        check_resumable(foreign, ["minimize"], space)
