"""Sweeps from the command line: ablations and optimiser comparisons as Hydra multiruns, the
experiment and launcher presets, ``task=compare``, and the ``hydra/sweeper=morti`` plugin."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import compose_run, morti_lab_command, python_command
from omegaconf import OmegaConf

from morti_lab.results.summary import JobRow
from morti_lab.run_spec import validate_run
from morti_lab.tasks.compare import group_choices, rollouts_to_converge, running_best

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).parent
TOY_APP_DIR = TESTS / "toy_app"
SWEEPER_DIR = ROOT / "plugins" / "hydra-morti-sweeper"
LIST_SWEEPERS = (
    "from hydra.core.plugins import Plugins\n"
    "from hydra.plugins.sweeper import Sweeper\n"
    "print(sorted(p.__name__ for p in Plugins.instance().discover(Sweeper)))\n"
)
TINY_ROLLOUT = ["rollout.entrainment_s=0.2", "rollout.evaluation_s=0.2", "task.write_trace=false"]
TOY_CAMPAIGN = [
    "task=campaign",
    "task.rollouts=6",
    "task.initial_random=3",
    "task.evaluator=quadratic",
    "executor=serial",
]


def morti_lab(cwd: Path, *args: str, timeout: int = 120) -> subprocess.CompletedProcess[str]:
    """``morti-lab <args>`` in a subprocess (in ``cwd``) that sees the toy evaluators and the
    sweeper source."""
    path = os.pathsep.join([str(TESTS), str(TESTS / "toy_plugin"), str(SWEEPER_DIR),
                            os.environ.get("PYTHONPATH", "")])
    return morti_lab_command(cwd, *args, timeout=timeout, env={**os.environ, "PYTHONPATH": path})


def summary_rows(sweep: Path) -> list[dict[str, str]]:
    with (sweep / "summary.csv").open() as stream:
        return list(csv.DictReader(stream))


def compose_with_hydra(overrides: list[str]):
    return compose_run(*overrides, hydra=True)


@pytest.mark.parametrize(
    ("experiment", "task", "swept"),
    [
        ("paper_campaign", "campaign", {"seed"}),
        ("reflex_ablation", "rollout", {"reflexes", "perturbations"}),  # seeds: task.seeds
        ("optimizer_comparison", "campaign", {"optimizer", "seed"}),
    ],
)
@pytest.mark.slow
def test_experiment_presets_compose_and_every_swept_value_validates(
    experiment: str, task: str, swept: set[str]
) -> None:
    cfg = compose_with_hydra([f"experiment={experiment}"])
    assert cfg.task.name == task
    params = dict(cfg.hydra.sweeper.params)
    assert set(params) == swept
    for key, values in params.items():
        for value in str(values).split(","):
            validate_run(compose_with_hydra([f"experiment={experiment}", f"{key}={value}"]))


def test_reflex_ablation_preset_rolls_out_ten_seeds_per_job() -> None:
    cfg = compose_with_hydra(["experiment=reflex_ablation"])
    assert list(cfg.task.seeds) == list(range(10))
    assert len(str(cfg.hydra.sweeper.params.reflexes).split(",")) == 6
    assert len(str(cfg.hydra.sweeper.params.perturbations).split(",")) == 5


def test_paper_campaign_preset_has_the_papers_budget() -> None:
    cfg = compose_with_hydra(["experiment=paper_campaign"])
    assert (cfg.task.rollouts, cfg.task.initial_random, cfg.optimizer.name) == (150, 15, "skopt_gp")


def test_slurm_launcher_preset_composes_onto_the_submitit_schema() -> None:
    cfg = compose_with_hydra(["hydra/launcher=slurm", "hydra.launcher.partition=cpu"])
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("submitit_launcher.SlurmLauncher")
    assert (launcher.partition, launcher.timeout_min, launcher.cpus_per_task) == ("cpu", 120, 4)
    assert OmegaConf.select(cfg, "hydra.launcher.array_parallelism") == 64


def test_joblib_launcher_preset_composes() -> None:
    cfg = compose_with_hydra(["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"])
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher")
    assert cfg.hydra.launcher.n_jobs == 2


def test_summary_callback_is_configured() -> None:
    cfg = compose_with_hydra([])
    assert cfg.hydra.callbacks.sweep_summary._target_ == "morti_lab.hydra_callbacks.SweepSummary"


@pytest.mark.slow
def test_reflex_ablation_multirun_leaves_a_summary(tmp_path: Path) -> None:
    reflexes = ["all", "none", "no_ltd", "no_etd", "no_eto", "no_lto"]
    result = morti_lab(
        tmp_path,
        "-m",
        "task=rollout",
        f"reflexes={','.join(reflexes)}",
        *TINY_ROLLOUT,
        f"hydra.sweep.dir={tmp_path}",
    )
    assert result.returncode == 0, result.stderr
    rows = summary_rows(tmp_path)
    assert [r["reflexes"] for r in rows] == reflexes
    assert [r["job"] for r in rows] == [str(i) for i in range(6)]
    assert all(r["status"] == "completed" for r in rows)
    for row in rows:  # the summary holds each job's own cost
        result = json.loads((tmp_path / row["job"] / "result.json").read_text())
        assert float(row["cost"]) == pytest.approx(result["cost"], rel=1e-9)
    assert {"distance_m", "normalized_torque", "reflex_activity.ltd"} <= set(rows[0])
    none = next(r for r in rows if r["reflexes"] == "none")
    assert all(float(none[f"reflex_activity.{name}"]) == 0.0 for name in ("ltd", "etd", "eto"))


@pytest.mark.slow
def test_gait_multirun_through_the_joblib_launcher(tmp_path: Path) -> None:
    gaits = ["trot", "bound", "pace", "walk"]
    result = morti_lab(
        tmp_path,
        "-m",
        "task=rollout",
        f"gait={','.join(gaits)}",
        *TINY_ROLLOUT,
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        f"hydra.sweep.dir={tmp_path}",
    )
    assert result.returncode == 0, result.stderr
    assert "Joblib.Parallel(n_jobs=2" in result.stdout + result.stderr
    rows = summary_rows(tmp_path)
    assert [r["gait"] for r in rows] == gaits
    assert all((tmp_path / r["dir"] / "job.json").exists() for r in rows)


@pytest.mark.slow
def test_optimizer_comparison_and_compare(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    result = morti_lab(
        tmp_path,
        "-m",
        *TOY_CAMPAIGN,
        "optimizer=skopt_gp,tpe,cmaes,random",
        "seed=0,1",
        f"hydra.sweep.dir={sweep}",
        timeout=180,
    )
    assert result.returncode == 0, result.stderr
    rows = summary_rows(sweep)
    assert [(r["optimizer"], r["seed"]) for r in rows] == [
        (o, s) for o in ("skopt_gp", "tpe", "cmaes", "random") for s in ("0", "1")
    ]
    assert all(r["status"] == "completed" and float(r["best_cost"]) >= 0 for r in rows)

    compared = morti_lab(
        tmp_path, "task=compare", f"task.sweep={sweep}", f"hydra.run.dir={tmp_path / 'c'}"
    )
    assert compared.returncode == 0, compared.stderr
    for optimizer in ("skopt_gp", "tpe", "cmaes", "random"):
        assert f"optimizer={optimizer}" in compared.stdout
    assert "median_rollouts_to_5pct" in compared.stdout
    assert "lowest median best cost: optimizer=" in compared.stdout
    for suffix in ("png", "pdf"):
        assert (sweep / f"best_cost_vs_rollouts.{suffix}").stat().st_size > 0
    with (sweep / "comparison.csv").open() as stream:
        table = list(csv.DictReader(stream))
    assert [row["choice"] for row in table] == [
        f"optimizer={o}" for o in ("skopt_gp", "tpe", "cmaes", "random")
    ]
    assert all(row["jobs"] == "2" for row in table)
    assert "campaign outcomes per choice" in compared.stdout
    with (sweep / "outcomes.csv").open() as stream:
        reached = list(csv.DictReader(stream))
    assert [row["choice"] for row in reached] == [row["choice"] for row in table]
    assert all(row["campaigns"] == "2" and row["best_le_3"].endswith("/2") for row in reached)
    assert {"falls", "falls_after_random", "feedback_change", "rollouts_to_3"} <= set(reached[0])


@pytest.mark.slow
@pytest.mark.parametrize("problem", ["missing", "empty"])
def test_compare_refuses_a_sweep_without_jobs_and_writes_nothing(
    tmp_path: Path, problem: str
) -> None:
    sweep = tmp_path / "sweep"
    if problem == "empty":
        sweep.mkdir()
    run_dir = tmp_path / "run"
    result = morti_lab(tmp_path, "task=compare", f"task.sweep={sweep}", f"hydra.run.dir={run_dir}")
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "task.sweep=" in result.stderr
    assert not run_dir.exists()
    assert not sweep.exists() or not any(sweep.iterdir())


@pytest.mark.slow
def test_morti_sweeper_drives_a_rollout_sweep_through_joblib(tmp_path: Path) -> None:
    result = morti_lab(
        tmp_path,
        "-m",
        "task=rollout",
        "hydra/sweeper=morti",
        "params.hip_amplitude=interval(5,20)",
        "hydra.sweeper.n_trials=4",
        "hydra.sweeper.batch_size=2",
        "hydra.sweeper.optimizer=random",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        *TINY_ROLLOUT,
        f"hydra.sweep.dir={tmp_path}",
    )
    assert result.returncode == 0, result.stderr
    assert (result.stdout + result.stderr).count("is launching 2 jobs") == 2
    results = OmegaConf.load(tmp_path / "optimization_results.yaml")
    assert results.n_trials == 4 and results.optimizer == "random"
    assert 5.0 <= results.best_params["params.hip_amplitude"] <= 20.0
    rows = summary_rows(tmp_path)
    assert len(rows) == 4
    assert min(float(r["cost"]) for r in rows) == pytest.approx(results.best_value)


@pytest.mark.slow
def test_sweep_syntax_outside_the_schema_fails_before_any_job(tmp_path: Path) -> None:
    result = morti_lab(
        tmp_path,
        "-m",
        "task=rollout",
        "hydra/sweeper=morti",
        "params.hip_amplitude=interval(5,50)",
        f"hydra.sweep.dir={tmp_path}",
    )
    assert result.returncode == 2
    assert "params.hip_amplitude=50.0: must lie in [0, 45]" in result.stderr
    assert not tmp_path.joinpath("0").exists()


MORTI_SWEEP = ["-m", "task=rollout", "hydra/sweeper=morti"]


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["hydra.sweeper.n_trials=-1"], "hydra.sweeper.n_trials=-1: must lie in [1, inf]"),
        (["hydra.sweeper.n_trials=abc"], "hydra.sweeper.n_trials=abc: must be an integer"),
        (["hydra.sweeper.n_trails=3"], "hydra.sweeper.n_trails=3: unknown key (did you mean"),
        (["hydra.sweeper.n_trials=3,4"], "hydra.sweeper.n_trials=3,4: takes one value"),
        (
            ["hydra.sweeper.optimizer_options.n_points=9", "params.hip_amplitude=10,20"],
            "hydra.sweeper.optimizer_options.n_points=9: not in the config: add it with +hydra.",
        ),
        (["params.hip_amplitude=tag(log,interval(0,9))"], "params.hip_amplitude=tag(log,inter"),
        ([], "hydra.sweeper.params=None: hydra/sweeper=morti needs a search space"),
    ],
)
@pytest.mark.slow
def test_the_sweepers_own_keys_fail_in_the_preflight(
    overrides: list[str], message: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """One line naming the key, before Hydra makes a directory (a sweep dir or ./multirun);
    the sweeper's checks of each key are its own tests'."""
    from morti_lab.cli_checks import ConfigError, preflight

    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as raised:
        preflight("morti_lab.conf", [*MORTI_SWEEP, *overrides, f"hydra.sweep.dir={tmp_path}/s"])
    assert message in str(raised.value) and "\n" not in str(raised.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_good_morti_sweep_and_other_sweepers_pass_the_preflight(tmp_path: Path) -> None:
    from morti_lab.cli_checks import preflight

    sweep_dir = f"hydra.sweep.dir={tmp_path / 'sweep'}"
    swept = "params.hip_amplitude=interval(5,20)"
    preflight("morti_lab.conf", [*MORTI_SWEEP, swept, "hydra.sweeper.n_trials=4", sweep_dir])
    preflight("morti_lab.conf", ["-m", "task=rollout", "hydra.sweeper.max_batch_size=2", sweep_dir])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_bad_sweeper_key_exits_2_with_one_line_and_writes_nothing(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    result = morti_lab(
        tmp_path, "-m", "task=rollout", "hydra/sweeper=morti", "hydra.sweeper.n_trials=-1",
        f"hydra.sweep.dir={sweep}",
    )
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip() == (
        "morti-lab: error: hydra.sweeper.n_trials=-1: must lie in [1, inf]"
    )
    assert list(tmp_path.iterdir()) == []  # neither the sweep dir nor ./multirun


@pytest.mark.slow
def test_morti_sweeper_minimises_any_hydra_app(tmp_path: Path) -> None:
    """The toy app returns (x - 2)^2; 12 GP trials over [-5, 5] find x = 2 closely."""
    env = {**os.environ, "PYTHONPATH": str(SWEEPER_DIR)}
    result = python_command(
        [str(TOY_APP_DIR / "toy_app.py"), "-m", "hydra/sweeper=morti", "x=interval(-5,5)",
         "label=choice(a,b)", "hydra.sweeper.n_trials=12", "hydra.sweeper.initial_random=4",
         f"hydra.sweep.dir={tmp_path}"], tmp_path, timeout=120, env=env)
    assert result.returncode == 0, result.stderr
    results = OmegaConf.load(tmp_path / "optimization_results.yaml")
    assert results.optimizer == "skopt_gp" and results.n_trials == 12
    assert results.best_value < 0.05
    assert abs(results.best_params.x - 2.0) < 0.25
    assert results.best_params.label in ("a", "b")
    assert len(summary_rows(tmp_path)) == 12


def test_morti_sweeper_source_is_discovered_by_hydra() -> None:
    env = {**os.environ, "PYTHONPATH": str(SWEEPER_DIR)}
    result = subprocess.run(
        [sys.executable, "-c", LIST_SWEEPERS], capture_output=True, text=True, timeout=60, env=env
    )
    assert "MortiSweeper" in result.stdout, result.stderr


def test_convergence_counts_rollouts_until_within_tolerance_of_the_final_best(
    tmp_path: Path,
) -> None:
    table = tmp_path / "rollouts.csv"
    table.write_text(
        "index,cost,failed\n2,3.0,False\n0,5.0,False\n1,,True\n3,2.05,False\n4,2.0,False\n"
    )
    curve = running_best(table)
    assert curve.tolist() == [5.0, 5.0, 3.0, 2.05, 2.0]
    assert rollouts_to_converge(curve, 0.05) == 4
    assert rollouts_to_converge(curve, 0.0) == 5


def test_choices_group_jobs_by_the_overrides_that_vary_apart_from_seed(tmp_path: Path) -> None:
    rows = [
        JobRow(
            job=i,
            status="completed",
            job_dir=tmp_path / str(i),
            overrides={"optimizer": optimizer, "seed": str(seed), "task.rollouts": "60"},
        )
        for i, (optimizer, seed) in enumerate([("tpe", 0), ("tpe", 1), ("random", 0)])
    ]
    choices = group_choices(rows, ("seed",))
    assert [(c.label, [r.job for r in c.rows]) for c in choices] == [
        ("optimizer=tpe", [0, 1]),
        ("optimizer=random", [2]),
    ]


def test_project_setup_installs_a_discoverable_sweeper() -> None:
    """The set-up installs the plugin with `pip install ./plugins/hydra-morti-sweeper` (not
    `-e`: Hydra cannot list a namespace package that an editable install exposes by hook)."""
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    result = subprocess.run(
        [sys.executable, "-c", LIST_SWEEPERS],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
        cwd=TESTS,
    )
    assert "MortiSweeper" in result.stdout, "install: pip install ./plugins/hydra-morti-sweeper"


@pytest.mark.slow
def test_best_cost_curves_leave_out_the_failure_penalty(tmp_path):
    import numpy as np

    from morti_lab.tasks.compare import Choice, plot_best_cost, walking_best

    curve = np.array([100.0, 100.0, 7.5, 4.0, 4.0, 2.6])
    shown = walking_best(curve, 100.0)
    assert np.isnan(shown[:2]).all() and list(shown[2:]) == [7.5, 4.0, 4.0, 2.6]
    choice = Choice(label="optimizer=x", rows=[], curves=[curve, np.full(6, 100.0)])
    paths = plot_best_cost([choice], "minmax", tmp_path, penalty=100.0)
    assert [p.suffix for p in paths] == [".png", ".pdf"] and all(p.is_file() for p in paths)


@pytest.mark.slow
def test_a_job_with_task_seeds_gives_one_summary_row_per_seed(tmp_path: Path) -> None:
    """task.seeds rolls out each seed into seed_<s>/ with one backend; summary.csv reads one row
    per seed, as if each seed had been a job of its own (the ablation study's 30 jobs)."""
    import json

    from morti_lab.results.summary import collect

    sweep = tmp_path / "sweep"
    done = morti_lab_command(
        tmp_path, "-m", "task=rollout", "reflexes=all,none", "task.seeds=[3,1]",
        "robot.initial.perturbation=2", "rollout.entrainment_s=1", "rollout.evaluation_s=1",
        "task.write_trace=false", f"hydra.sweep.dir={sweep}")
    assert done.returncode == 0, done.stderr
    rows = collect(sweep)
    assert [(r.overrides["reflexes"], r.overrides["seed"]) for r in rows] == [
        ("all", "1"), ("all", "3"), ("none", "1"), ("none", "3")]
    for row in rows:
        seed_dir = row.job_dir / f"seed_{row.overrides['seed']}"
        result = json.loads((seed_dir / "result.json").read_text())
        assert row.figures["cost"] == result["cost"]
        assert row.dir_name == f"{row.job_dir.name}/seed_{row.overrides['seed']}"
    assert rows[0].figures["x_body_m"] != rows[1].figures["x_body_m"]  # the seeds differ
    text = (sweep / "summary.csv").read_text()
    assert text.count("\n") == 5 and "seed" in text.splitlines()[0]
