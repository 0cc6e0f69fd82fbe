"""Multi-objective campaigns: ``task.objectives``/``task.maximize`` with ``optimizer=nsga2`` or
``tpe``, the Pareto front in campaign.json, its figure in ``task=report``, the hypervolume in
``task=compare``, the composition errors and the resume."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import compose_run
from test_campaign import campaign, cli, journal_rows

from morti_lab.app import run_task
from morti_lab.campaign import SUMMARY_FILE
from morti_lab.config import ConfigError
from morti_lab.optimizers.base import Optimizer
from morti_lab.optimizers.optuna_samplers import Nsga2Options, TpeOptions, make_nsga2, make_tpe
from morti_lab.optimizers.space import SearchSpace
from morti_lab.results.pareto import hypervolume, hypervolume_curve, non_dominated
from morti_lab.run_spec import validate_run
from morti_lab.tasks.campaign import CampaignOptions

TWO = "task.objectives=[cost,normalized_torque]"
SHORT = ("task.rollouts=12", "task.initial_random=4")
SPACE = SearchSpace.from_config(CampaignOptions().space)


def mo_campaign(run_dir: Path, *overrides: str, optimizer: str = "nsga2") -> dict:
    campaign(run_dir, f"optimizer={optimizer}", TWO, *SHORT, *overrides, evaluator="tradeoff")
    return json.loads((run_dir / SUMMARY_FILE).read_text())


def dominates(a: list[float], b: list[float]) -> bool:
    return all(x <= y for x, y in zip(a, b, strict=True)) and a != b


def expected_front(rows: list[dict], objectives: list[str], maximize: list[str]) -> list[int]:
    sign = {name: -1.0 if name in maximize else 1.0 for name in objectives}
    ok = [(r["index"], [sign[n] * r[n] for n in objectives]) for r in rows if not r["failed"]]
    return [i for i, v in ok if not any(dominates(w, v) for _, w in ok)]


def test_an_nsga2_campaign_writes_the_non_dominated_rollouts_as_its_front(tmp_path):
    summary = mo_campaign(tmp_path, "task.rollouts=16")
    rows = journal_rows(tmp_path)
    assert len(rows) == 16 and any(r["failed"] for r in rows)
    front = summary["pareto_front"]
    objectives = ["cost", "normalized_torque"]
    assert [p["index"] for p in front] == expected_front(rows, objectives, [])
    assert len(front) >= 2  # the toy evaluator's cost and torque conflict
    for point in front:
        row = rows[point["index"]]
        assert point["objectives"] == {n: row[n] for n in objectives}
        assert point["params"] == {n: row[n] for n in SPACE.names}
    assert summary["objectives"] == objectives and summary["maximize"] == []
    assert summary["optimizer"] == "nsga2" and summary["best_cost"] == min(
        r["cost"] for r in rows
    )


def test_tpe_maximises_the_objectives_named_in_maximize(tmp_path):
    summary = mo_campaign(
        tmp_path,
        "task.objectives=[normalized_torque,distance_m]",
        "task.maximize=[distance_m]",
        optimizer="tpe",
    )
    rows = journal_rows(tmp_path)
    objectives = ["normalized_torque", "distance_m"]
    indices = [p["index"] for p in summary["pareto_front"]]
    assert indices == expected_front(rows, objectives, ["distance_m"])
    farthest = max((r for r in rows if not r["failed"]), key=lambda r: r["distance_m"])
    assert farthest["index"] in indices
    assert indices != expected_front(rows, objectives, [])


def test_the_default_campaign_never_tells_objective_vectors(tmp_path, monkeypatch):
    def refuse(self, *args, **kwargs):
        raise AssertionError("a single-objective campaign took the multi-objective path")

    monkeypatch.setattr(Optimizer, "use_objectives", refuse)
    monkeypatch.setattr(Optimizer, "tell_vectors", refuse)
    campaign(tmp_path, "optimizer=tpe", *SHORT)
    summary = json.loads((tmp_path / SUMMARY_FILE).read_text())
    assert not {"pareto_front", "objectives", "maximize"} & set(summary)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["optimizer=cmaes", TWO], "optimizer=cmaes optimises the cost alone; for objectives "
         "other than [cost] choose optimizer=nsga2 or optimizer=tpe"),
        (["optimizer=skopt_gp", TWO], "optimizer=skopt_gp optimises the cost alone"),
        (["optimizer=random", "task.objectives=[distance_m]"], "optimizer=random optimises"),
        (["optimizer=nsga2", "task.objectives=[cost,torque]"], "is no journal column"),
        (["optimizer=nsga2", "task.objectives=[cost,hip_offset]"], "is no journal column"),
        (["optimizer=nsga2", "task.objectives=[cost,cost]"], "names 'cost' twice"),
        (["optimizer=nsga2", "task.objectives=[]"], "at least one journal column"),
        (["optimizer=nsga2", TWO, "task.maximize=[distance_m]"], "'distance_m' is not in"),
    ],
)
def test_bad_objectives_fail_at_composition_naming_the_key(overrides, message):
    with pytest.raises(ConfigError) as error:
        validate_run(compose_run(*overrides))
    text = str(error.value)
    assert text.startswith(("task.objectives=", "task.maximize=")) and "\n" not in text
    assert message in text


@pytest.mark.slow
def test_several_objectives_with_skopt_are_one_line_and_exit_2_nothing_written(tmp_path):
    run_dir = tmp_path / "run"
    process = cli(run_dir, "optimizer=skopt_gp", TWO)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 2, err
    assert err.count("\n") == 1 and err.startswith("morti-lab: error: task.objectives=")
    assert not run_dir.exists()


@pytest.mark.slow
def test_a_resumed_multi_objective_campaign_rebuilds_from_the_journal(tmp_path):
    mo_campaign(tmp_path, "task.rollouts=14")
    journal = tmp_path / "rollouts.csv"
    lines = journal.read_text().splitlines(keepends=True)
    journal.write_text("".join(lines[:9]))
    kept = journal_rows(tmp_path)
    (tmp_path / SUMMARY_FILE).unlink()
    run_task(compose_run(f"task.resume={tmp_path}", "executor=serial"), tmp_path)
    rows = journal_rows(tmp_path)
    assert len(rows) == 14 and rows[:8] == kept
    assert len({tuple(r[n] for n in SPACE.names) for r in rows}) == 14
    summary = json.loads((tmp_path / SUMMARY_FILE).read_text())
    assert summary["resumed_rows"] == 8 and summary["optimizer"] == "nsga2"
    assert [p["index"] for p in summary["pareto_front"]] == expected_front(
        rows, ["cost", "normalized_torque"], []
    )


def test_nsga2_rebuilt_from_journal_rows_has_the_generations_of_the_live_run():
    live = make_nsga2(Nsga2Options(population_size=4), SPACE, 0, 4)
    live.use_objectives(2)
    rng = np.random.default_rng(0)
    for i in range(13):
        point = live.ask(1)[0]
        live.tell_vectors([point], [None if i % 5 == 4 else list(rng.random(2))])
    rebuilt = make_nsga2(Nsga2Options(population_size=4), SPACE, 0, 4)
    rebuilt.use_objectives(2)
    trials = live._study.trials
    rebuilt.tell_vectors([t.params for t in trials], [t.values for t in trials])
    key = "NSGAIISampler:generation"
    again = rebuilt._study.trials
    assert [t.system_attrs[key] for t in again] == [t.system_attrs[key] for t in trials]
    assert [t.state for t in again] == [t.state for t in trials]
    assert [t.values for t in again] == [t.values for t in trials]
    assert max(t.system_attrs[key] for t in again) == 2


def test_multi_objective_tpe_takes_vectors_and_failures():
    tpe = make_tpe(TpeOptions(), SPACE, 0, 2)
    tpe.use_objectives(2)
    points = tpe.ask(3)
    tpe.tell_vectors(points, [[1.0, 2.0], None, [2.0, 1.0]])
    states = [t.state.name for t in tpe._study.trials]
    assert states == ["COMPLETE", "FAIL", "COMPLETE"]
    with pytest.raises(ValueError, match="2 finite values"):
        tpe.tell_vectors(tpe.ask(1), [[1.0, math.nan]])
    with pytest.raises(ValueError, match="before anything is told"):
        tpe.use_objectives(3)


def test_a_single_objective_optimizer_refuses_vectors():
    cmaes = __import__("morti_lab.optimizers.optuna_samplers", fromlist=["x"])
    optimizer = cmaes.make_cmaes(cmaes.CmaesOptions(), SPACE, 0, 2)
    with pytest.raises(ValueError, match="single cost"):
        optimizer.use_objectives(2)


def test_hypervolume_of_known_fronts():
    front = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0], [3.0, 3.0]])
    assert hypervolume(front, [4.0, 4.0]) == pytest.approx(6.0)
    assert hypervolume(np.array([[5.0, 1.0]]), [4.0, 4.0]) == 0.0
    cube = np.array([[0.0, 0.0, 0.0]])
    assert hypervolume(cube, [1.0, 2.0, 3.0]) == pytest.approx(6.0)
    two = np.array([[0.0, 1.0, 1.0], [1.0, 0.0, 0.0]])  # boxes of 2 and 4, overlapping in 1
    assert hypervolume(two, [2.0, 2.0, 2.0]) == pytest.approx(5.0)
    assert list(hypervolume_curve([[3.0, 3.0], None, [1.0, 1.0]], [4.0, 4.0])) == [1.0, 1.0, 9.0]
    assert list(non_dominated(front)) == [True, True, True, False]


@pytest.mark.slow
def test_report_draws_the_front_and_marks_the_paper_where_it_has_values(tmp_path):
    from morti_lab.plots.campaign import pareto

    summary = mo_campaign(tmp_path)
    run_task(compose_run("task=report", f"task.run={tmp_path}", "task.rerun_best=false"),
             tmp_path / "hydra")
    report = (tmp_path / "report.md").read_text()
    assert "![Pareto front of cost and normalized_torque" in report
    assert "Normalised torque: no paper value on our scale." in report
    for point in summary["pareto_front"]:
        assert f"| {point['index']} | " in report
    assert (tmp_path / "pareto_front.png").stat().st_size > 0
    rollouts = pd.read_csv(tmp_path / "rollouts.csv")
    plotted = pareto(rollouts, ["cost", "normalized_torque"], [], tmp_path / "fig")
    assert list(plotted.series["front_index"]) == [p["index"] for p in summary["pareto_front"]]
    assert plotted.series["paper"] == {"cost": 2.59}
    three = pareto(rollouts, ["cost", "term_feedback", "normalized_torque"], [], tmp_path / "f3")
    assert three.series["pairs"] == [("cost", "term_feedback"), ("cost", "normalized_torque"),
                                     ("term_feedback", "normalized_torque")]
    assert three.series["paper"] == {"cost": 2.59, "term_feedback": 0.13}
    assert three.series["no_paper_value"] == ["normalized_torque"]


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> Path:
    sweep = tmp_path_factory.mktemp("sweep")
    make_sweep(sweep)
    return sweep


def make_sweep(sweep: Path, *overrides: str) -> None:
    for job, (optimizer, seed) in enumerate([("nsga2", 0), ("nsga2", 1), ("tpe", 0)]):
        job_dir = sweep / str(job)
        (job_dir / ".hydra").mkdir(parents=True)
        (job_dir / ".hydra" / "overrides.yaml").write_text(
            yaml.safe_dump([f"optimizer={optimizer}", f"seed={seed}"])
        )
        campaign(job_dir, f"optimizer={optimizer}", f"seed={seed}", TWO, *SHORT, *overrides,
                 evaluator="tradeoff")


@pytest.mark.slow
def test_compare_gives_the_hypervolume_of_multi_objective_sweeps(swept, tmp_path, capsys):
    tmp_path = tmp_path / "sweep"
    shutil.copytree(swept, tmp_path)
    reference = "task.reference_point=[20.0,5.0]"
    run_task(compose_run("task=compare", f"task.sweep={tmp_path}", reference), tmp_path / "c")
    out = capsys.readouterr().out
    assert "against the reference point cost=20, normalized_torque=5" in out
    assert "largest median hypervolume: optimizer=" in out
    table = pd.read_csv(tmp_path / "comparison.csv").set_index("choice")
    expected = []
    for job in ("0", "1"):
        rows = pd.read_csv(tmp_path / job / "rollouts.csv")
        ok = rows[~rows["failed"].astype(bool)]
        expected.append(hypervolume(ok[["cost", "normalized_torque"]].to_numpy(), [20.0, 5.0]))
    assert table.loc["optimizer=nsga2", "median_hypervolume"] == pytest.approx(np.median(expected))
    assert (tmp_path / "hypervolume_vs_rollouts.png").stat().st_size > 0


@pytest.mark.slow
def test_a_wrong_reference_point_on_the_command_line_is_one_line_nothing_written(swept, tmp_path):
    process = cli(tmp_path / "c", "task=compare", f"task.sweep={swept}",
                  "task.reference_point=[1,2,3]")
    out, err = process.communicate(timeout=120)
    assert process.returncode == 2
    assert err == ("morti-lab: error: task.reference_point=[1.0, 2.0, 3.0]: needs one value per "
                   "objective: cost, normalized_torque\n")
    assert not (tmp_path / "c").exists() and not (swept / "summary.csv").exists()


def test_compare_refuses_a_reference_point_of_the_wrong_length(swept, tmp_path):
    with pytest.raises(ConfigError, match=r"task\.reference_point=\[1\.0\]: needs one value per "
                       "objective: cost, normalized_torque"):
        run_task(compose_run("task=compare", f"task.sweep={swept}", "task.reference_point=[1]"),
                 tmp_path / "c")
    assert not (swept / "summary.csv").exists()


def test_compare_refuses_campaigns_of_different_objectives(swept, tmp_path):
    sweep = tmp_path / "sweep"
    shutil.copytree(swept, sweep)
    config_file = sweep / "2" / "campaign_config.yaml"
    config = yaml.safe_load(config_file.read_text())
    config["task"]["objectives"] = ["cost", "distance_m"]
    config_file.write_text(yaml.safe_dump(config))
    with pytest.raises(ConfigError, match=f"task.sweep={sweep}: its campaigns optimise differ"):
        run_task(compose_run("task=compare", f"task.sweep={sweep}"), tmp_path / "c")
    assert not (sweep / "summary.csv").exists()


@pytest.mark.slow
def test_the_default_reference_lies_beyond_the_worst_rollout(swept, tmp_path, capsys):
    tmp_path = tmp_path / "sweep"
    shutil.copytree(swept, tmp_path)
    run_task(compose_run("task=compare", f"task.sweep={tmp_path}"), tmp_path / "c")
    worst = pd.concat(
        pd.read_csv(tmp_path / j / "rollouts.csv").query("not failed") for j in ("0", "1", "2")
    )[["cost", "normalized_torque"]]
    reference = worst.max() + 0.1 * (worst.max() - worst.min())
    out = capsys.readouterr().out
    assert (f"cost={reference['cost']:.6g}, normalized_torque="
            f"{reference['normalized_torque']:.6g}") in out

