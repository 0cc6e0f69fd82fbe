"""The report task and the figures behind it, on synthetic rollout and campaign files whose
answers are known: each figure is written and the data it draws is checked (not its pixels)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import morti_lab_command
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf, open_dict

from morti_lab import LEGS
from morti_lab.app import run_task
from morti_lab.config import ConfigError
from morti_lab.cpg.params import CpgParams
from morti_lab.plots import campaign as campaign_plots
from morti_lab.plots import trace_figures
from morti_lab.reflexes.base import recorded_reflex_names
from morti_lab.results.result import RolloutResult
from morti_lab.results.trace import Trace, trace_columns
from morti_lab.run_spec import validate_run

DT = 0.002  # s
FREQUENCY = 1.0  # Hz
TROT_OFFSETS = np.array([0.0, 0.5, 0.5, 0.0])  # stride fractions, FL FR HL HR
DUTY = np.array([0.60, 0.50, 0.45, 0.55])  # contact share per leg of the synthetic gait
REFLEX_SHARE = {"ltd": 0.07, "etd": 0.05, "eto": 0.09, "lto": 0.08}  # of each stride, FL and FR
PARAMS = {"hip_offset": 2.0, "hip_amplitude": 14.0, "knee_amplitude": 30.0, "knee_offset": 5.0,
          "frequency": FREQUENCY, "knee_phase_shift": 0.2, "duty_factor_front": 0.6,
          "duty_factor_hind": 0.45, "overswing": 0.1}


def make_trace(duration: float = 20.0) -> Trace:
    """A trot whose leg j is in contact for the first DUTY[j] of each of its strides, hip and knee
    following S5/S6 with the stance share DUTY[j] and each reflex active for REFLEX_SHARE."""
    t = np.arange(0.0, duration, DT)
    cycle = np.mod(FREQUENCY * t[:, None] - TROT_OFFSETS[None, :], 1.0)  # (n, 4)
    stance = cycle < DUTY[None, :]
    warped = np.where(stance, math.pi * cycle / DUTY,
                      math.pi + math.pi * (cycle - DUTY) / (1.0 - DUTY))
    params = CpgParams(**PARAMS)
    hip = params.per_leg("hip_offset") + params.per_leg("hip_amplitude") * np.cos(warped)
    knee = params.per_leg("knee_offset") + params.per_leg("knee_amplitude") * np.where(
        stance, 0.0, np.sin(np.clip(warped - math.pi, 0.0, math.pi)))
    columns = {name: np.zeros_like(t) for name in trace_columns()}
    columns.update(t=t, x=0.27 * t, z=np.full_like(t, 0.35))
    start = 0.0
    for j, leg in enumerate(LEGS):
        columns[f"phase_{leg}"] = 2.0 * math.pi * cycle[:, j]
        columns[f"contact_{leg}"] = stance[:, j].astype(float)
        columns[f"hip_des_{leg}"] = columns[f"hip_{leg}"] = hip[:, j]
        columns[f"knee_des_{leg}"] = columns[f"knee_{leg}"] = knee[:, j]
        start = 0.0
        for name, share in REFLEX_SHARE.items():
            if leg in ("FL", "FR"):
                columns[f"reflex_{name}_{leg}"] = (
                    (cycle[:, j] >= start) & (cycle[:, j] < start + share)).astype(float)
            start += share
    return Trace(columns)


def write_rollout(run_dir: Path, duration: float = 12.0, params: dict | None = None) -> Trace:
    run_dir.mkdir(parents=True, exist_ok=True)
    trace = make_trace(duration)
    trace.to_csv(run_dir / "trace.csv")
    RolloutResult(
        cost=2.7, terms={"feedback": 0.2, "distance": 1.7, "periodicity": 0.0, "contact": 0.05,
                         "pitch": 0.75},
        raw_terms={}, failed=False, fell_at_s=None, distance_m=5.4, normalized_torque=1.1,
        reflex_activity={name: 100 * share for name, share in REFLEX_SHARE.items()},
        params={**PARAMS, **(params or {})}, sim_time_s=duration, wall_time_s=1.0,
    ).to_json(run_dir / "result.json")
    return trace


def make_rollouts(n: int = 40, seed: int = 3) -> pd.DataFrame:
    """A campaign table: costs drifting down with noise, failures (cost 100) at known indices."""
    rng = np.random.default_rng(seed)
    index = np.arange(n)
    terms = {
        "feedback": 1.0 * np.exp(-index / 15) + 0.1 + 0.05 * rng.random(n),
        "distance": 3.0 * np.exp(-index / 20) + 1.6 + 0.2 * rng.random(n),
        "periodicity": 0.1 * rng.random(n),
        "contact": 0.05 * rng.random(n),
        "pitch": 0.8 + 0.1 * rng.random(n),
    }
    frame = pd.DataFrame({
        "index": index,
        "hip_offset": rng.uniform(-5, 5, n), "hip_amplitude": rng.uniform(5, 20, n),
        "duty_factor_front": rng.uniform(0.3, 0.6, n), "duty_factor_hind": rng.uniform(0.3, 0.6, n),
        "knee_phase_shift": rng.uniform(-0.6, 0.6, n), "overswing": rng.uniform(-0.6, 0.6, n),
        **{f"term_{name}": values for name, values in terms.items()},
    })
    frame["cost"] = sum(terms.values())
    frame["failed"] = False
    failed = [1, 4, 5, 22]
    frame.loc[failed, "failed"] = True
    frame.loc[failed, "cost"] = 100.0
    frame.loc[failed, [f"term_{name}" for name in terms]] = np.nan
    frame["fell_at_s"] = np.where(frame["failed"], 3.0, np.nan)
    frame["distance_m"] = 9.0 / frame["term_distance"]
    frame["normalized_torque"] = 2.5 - 1.5 * index / n + 0.1 * rng.random(n)
    frame.loc[failed, "normalized_torque"] = np.nan
    for name in recorded_reflex_names():
        frame[f"reflex_{name}"] = 5.0 + rng.random(n)
    frame["wall_time_s"] = 20.0
    frame["worker"] = "pid-1"
    frame["failure_reason"] = np.where(frame["failed"], "fell at 3.00 s", "")
    return frame


def write_campaign(run_dir: Path, with_best_trace: bool = True) -> pd.DataFrame:
    run_dir.mkdir(parents=True, exist_ok=True)
    rollouts = make_rollouts()
    rollouts.to_csv(run_dir / "rollouts.csv", index=False)
    best = campaign_plots.best_row(rollouts)
    (run_dir / "campaign.json").write_text(json.dumps({"best_cost": float(best["cost"])}))
    names = ("hip_offset", "hip_amplitude", "duty_factor_front", "duty_factor_hind",
             "knee_phase_shift", "overswing")
    best_params = {k: float(best[k]) for k in names}
    OmegaConf.save(OmegaConf.create(best_params), run_dir / "best_params.yaml")
    if with_best_trace:
        write_rollout(run_dir / "best_rollout", params=best_params)
    return rollouts


def report_config(run: Path, *overrides: str):
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        return compose("config", overrides=["task=report", f"task.run={run}", *overrides])


def linked_files(markdown: str) -> list[str]:
    return re.findall(r"\]\(([^)]+)\)", markdown)


@pytest.mark.slow
def test_running_minimum_follows_the_cost_and_marks_failures(tmp_path):
    rollouts = make_rollouts()
    plotted = campaign_plots.reward(rollouts, tmp_path)
    series = plotted.series
    assert np.all(np.diff(series["running_min"]) <= 0)
    np.testing.assert_allclose(series["running_min"], rollouts["cost"].cummin())
    assert list(series["failed_index"]) == [1, 4, 5, 22]
    ok = rollouts[~rollouts["failed"]]
    assert series["best_index"] == int(ok.loc[ok["cost"].idxmin(), "index"])
    assert series["best_cost"] == pytest.approx(series["running_min"][-1])
    assert [p.name for p in plotted.paths] == ["fig5a_reward.png", "fig5a_reward.pdf"]
    assert all(p.stat().st_size > 1000 for p in plotted.paths)


@pytest.mark.slow
def test_terms_and_torque_figures_leave_out_failed_rollouts(tmp_path):
    rollouts = make_rollouts()
    terms = campaign_plots.reward_terms(rollouts, tmp_path).series
    torque = campaign_plots.normalized_torque(rollouts, tmp_path, trend_window=5).series
    expected = rollouts.loc[~rollouts["failed"], "index"].to_numpy()
    np.testing.assert_array_equal(terms["index"], expected)
    np.testing.assert_array_equal(torque["index"], expected)
    assert set(terms["terms"]) == set(campaign_plots.TERMS)
    assert not np.isnan(terms["terms"]["distance"]).any()
    ok = rollouts[~rollouts["failed"]]
    np.testing.assert_allclose(torque["trend"][4], ok["normalized_torque"].iloc[:5].mean())
    assert (tmp_path / "fig5b_reward_terms.pdf").is_file()
    assert (tmp_path / "fig6_normalized_torque.png").is_file()


@pytest.mark.slow
def test_feedback_figure_compares_the_first_and_last_30_rollouts(tmp_path):
    rollouts = make_rollouts(n=70)
    plotted = campaign_plots.feedback(rollouts, tmp_path)
    ok = rollouts[~rollouts["failed"]]
    first = ok[ok["index"] < 30]["term_feedback"].median()
    last = ok[ok["index"] >= 40]["term_feedback"].median()
    assert plotted.series["first_median"] == pytest.approx(first)
    assert plotted.series["last_median"] == pytest.approx(last)
    assert plotted.series["last_median"] < plotted.series["first_median"]  # decays by design
    np.testing.assert_array_equal(plotted.series["index"], ok["index"].to_numpy())
    assert (tmp_path / "feedback_over_rollouts.png").stat().st_size > 1000
    for row, value in enumerate(plotted.series["incumbent"]):  # the current minimum's feedback
        so_far = ok[ok["index"] <= rollouts["index"].iloc[row]]
        expected = so_far.loc[so_far["cost"].idxmin(), "term_feedback"] if len(so_far) else None
        assert value == pytest.approx(expected) if expected is not None else np.isnan(value)
    summary = campaign_plots.summary(rollouts)
    assert summary["feedback_first_30"] == pytest.approx(first)
    assert summary["failed_in_first_15"] == 3  # rows 1, 4 and 5 of make_rollouts


def test_the_current_minimums_feedback_skips_failures_and_worse_rollouts():
    frame = pd.DataFrame({"cost": [100.0, 3.0, 5.0, 2.0, 1.0], "failed": [1, 0, 0, 0, 1],
                          "term_feedback": [np.nan, 0.5, 0.1, 0.2, 0.9]})
    got = campaign_plots.incumbent_feedback(frame, "term_feedback")
    np.testing.assert_array_equal(got, [np.nan, 0.5, 0.5, 0.2, 0.2])


@pytest.mark.parametrize("written", [["true", "false"], ["True", "False"], [1, 0], [True, False]])
def test_failed_column_is_read_in_any_spelling(written):
    frame = pd.DataFrame({"failed": written})
    assert list(campaign_plots.failed_mask(frame)) == [True, False]


def test_term_columns_accept_plain_names():
    plain = make_rollouts().rename(columns=lambda c: c.removeprefix("term_"))
    assert campaign_plots.term_columns(plain) == {n: n for n in campaign_plots.TERMS}
    prefixed = campaign_plots.term_columns(make_rollouts())
    assert prefixed == {n: f"term_{n}" for n in campaign_plots.TERMS}


def test_footfall_duty_per_leg_matches_the_contact_share(tmp_path):
    trace = make_trace()
    plotted = trace_figures.footfall(trace, FREQUENCY, tmp_path, n_strides=10, bins=50)
    series = plotted.series
    assert series["strides"] == 10
    np.testing.assert_allclose(series["duty"], DUTY, atol=0.01)
    np.testing.assert_allclose(series["contact"].mean(axis=0), DUTY, atol=0.01)
    assert series["contact"][0, 0] == 1.0  # the folded cycle starts at FL's touchdown
    assert series["contact"][-1, 0] == 0.0
    assert all(p.is_file() for p in plotted.paths)


def test_footfall_uses_the_strides_a_short_trace_has(tmp_path):
    series = trace_figures.fold_contacts(make_trace(3.5), FREQUENCY, n_strides=10)
    assert series["strides"] == 3
    np.testing.assert_allclose(series["duty"], DUTY, atol=0.01)
    with pytest.raises(ValueError, match="less than one stride"):
        trace_figures.fold_contacts(make_trace(0.5), FREQUENCY)


@pytest.mark.slow
def test_cpg_figure_marks_the_parameters(tmp_path):
    params = CpgParams(**PARAMS)
    plotted = trace_figures.cpg_trajectories(make_trace(), params, tmp_path, n_strides=2)
    series = plotted.series
    assert series["commanded_duty"] == pytest.approx(0.6, abs=0.01)
    assert series["levels"]["hip_max"] == pytest.approx(16.0)
    assert series["levels"]["hip_min"] == pytest.approx(-12.0)
    assert series["levels"]["knee_max"] == pytest.approx(35.0)
    assert series["hip_des"].max() == pytest.approx(16.0, abs=0.01)
    assert len(series["toe_off_s"]) == 2
    assert series["phase"].shape == (len(series["t"]), 4)
    assert (tmp_path / "fig4a_cpg_trajectories.pdf").is_file()


@pytest.mark.slow
def test_reflex_figure_shows_each_reflex_share(tmp_path):
    plotted = trace_figures.reflex_activity(make_trace(), FREQUENCY, tmp_path, n_strides=3)
    series = plotted.series
    assert list(series["active"]) == list(recorded_reflex_names())
    for name, share in REFLEX_SHARE.items():
        np.testing.assert_allclose(series["activity_percent"][name], 100 * share, atol=0.2)
    np.testing.assert_allclose(series["contact"].mean(axis=0), DUTY[:2], atol=0.01)
    assert (tmp_path / "fig4b_reflex_activity.png").is_file()


def test_table_s6_puts_the_best_parameters_beside_the_paper():
    best = {"hip_offset": 1.234, "hip_amplitude": 17.5, "knee_amplitude": 30.0,
            "knee_phase_shift": 0.321, "overswing": -0.05, "duty_factor_front": 0.47,
            "duty_factor_hind": 0.52}
    table = campaign_plots.table_s6(best, {"hip_offset": (-5.0, 5.0),
                                           "knee_phase_shift": (-0.2 * math.pi, 0.2 * math.pi)})
    rows = {line.split("|")[1].strip(): line for line in table.splitlines()[2:]}
    assert len(rows) == 7
    assert "| 1.23° | 0.00° | -0.45° | [-5, 5]° | [-5, 5]° |" in rows["Θ_hipOffset (`hip_offset`)"]
    assert "0.32 rad | 0.10 rad | 0.80 rad" in rows["δ_φ,knee (`knee_phase_shift`)"]
    assert "[-0.2π, 0.2π] rad" in rows["δ_φ,knee (`knee_phase_shift`)"]
    assert "| 0.47 | 0.56 | 0.55 | [0.3, 0.6] |" in rows["D_front (`duty_factor_front`)"]
    assert "fixed" in rows["Θ_kneeAmplitude (`knee_amplitude`)"]


@pytest.mark.slow
def test_report_of_a_rollout_writes_and_links_its_figures(tmp_path):
    write_rollout(tmp_path)
    run_task(report_config(tmp_path), tmp_path / "hydra")
    text = (tmp_path / "report.md").read_text()
    links = linked_files(text)
    for stem in ("fig4a_cpg_trajectories", "fig4b_reflex_activity", "figS3_footfall"):
        assert f"{stem}.png" in links and f"{stem}.pdf" in links
    assert all((tmp_path / link).is_file() for link in links)
    assert "| LTD | 7 | 7 |" in text
    assert "rollout.mp4" not in links
    assert not (tmp_path / "fig5a_reward.png").exists()
    (tmp_path / "rollout.mp4").write_bytes(b"mp4")
    run_task(report_config(tmp_path), tmp_path / "hydra")
    assert "rollout.mp4" in linked_files((tmp_path / "report.md").read_text())


@pytest.mark.slow
def test_report_of_a_campaign_adds_its_best_rollout_and_table(tmp_path):
    rollouts = write_campaign(tmp_path)
    run_task(report_config(tmp_path), tmp_path / "hydra")
    text = (tmp_path / "report.md").read_text()
    links = linked_files(text)
    for stem in ("fig5a_reward", "fig5b_reward_terms", "fig6_normalized_torque",
                 "feedback_over_rollouts", "fig4a_cpg_trajectories", "fig4b_reflex_activity",
                 "figS3_footfall"):
        assert f"{stem}.png" in links and f"{stem}.pdf" in links
    assert "table_s6.md" in links
    assert all((tmp_path / link).exists() for link in links)
    best = campaign_plots.best_row(rollouts)
    table = (tmp_path / "table_s6.md").read_text()
    assert f"| {best['hip_amplitude']:.2f}° | 16.00° |" in table
    assert f"| {best['duty_factor_hind']:.2f} | 0.56 |" in table
    assert "| Failed rollouts | 4 (10%) | 16 (11%) |" in text
    assert f"rollout {int(best['index'])}" in text


@pytest.mark.slow
def test_report_reruns_the_best_rollout_with_the_saved_config(tmp_path, monkeypatch):
    rollouts = write_campaign(tmp_path, with_best_trace=False)
    saved = {"seed": 7, "task": {"name": "campaign", "write_trace": False},
             "params": {"knee_amplitude": 30.0, "frequency": 1.0}, "hydra": {"run": {}}}
    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(OmegaConf.create(saved), tmp_path / ".hydra" / "config.yaml")
    calls = []

    def fake_evaluate(cfg, params, seed, run_dir=None):
        calls.append((cfg, params, seed, run_dir))
        write_rollout(run_dir, params=params)

    import morti_lab.rollout as rollout_task

    monkeypatch.setattr(rollout_task, "evaluate", fake_evaluate)
    run_task(report_config(tmp_path), tmp_path / "hydra")
    (cfg, params, seed, run_dir), = calls
    best = campaign_plots.best_row(rollouts)
    assert run_dir == tmp_path / "best_rollout"
    assert seed == 7 and "hydra" not in cfg and cfg["task"]["write_trace"] is True
    assert params["hip_amplitude"] == pytest.approx(best["hip_amplitude"])
    assert params["knee_amplitude"] == 30.0
    assert (tmp_path / "figS3_footfall.png").is_file()


@pytest.mark.slow
def test_report_reruns_a_stale_best_rollout(tmp_path, monkeypatch):
    write_campaign(tmp_path, with_best_trace=False)
    write_rollout(tmp_path / "best_rollout", params={"hip_amplitude": 5.5})
    OmegaConf.save(OmegaConf.create({"seed": 0, "task": {}, "params": {}}),
                   tmp_path / "campaign_config.yaml")
    calls = []

    import morti_lab.rollout as rollout_task

    monkeypatch.setattr(rollout_task, "evaluate",
                        lambda cfg, params, seed, run_dir=None: calls.append(params)
                        or write_rollout(run_dir, params=params))
    run_task(report_config(tmp_path), tmp_path / "hydra")
    assert len(calls) == 1 and calls[0]["hip_amplitude"] != 5.5
    run_task(report_config(tmp_path), tmp_path / "hydra")
    assert len(calls) == 1  # the re-run rollout is kept and reused


@pytest.mark.slow
def test_report_without_a_trace_or_config_says_so(tmp_path):
    write_campaign(tmp_path, with_best_trace=False)
    run_task(report_config(tmp_path, "task.rerun_best=false"), tmp_path / "hydra")
    text = (tmp_path / "report.md").read_text()
    assert "No trace of the best rollout was kept" in text
    assert (tmp_path / "fig5a_reward.png").is_file()
    assert not (tmp_path / "fig4a_cpg_trajectories.png").exists()


@pytest.mark.parametrize("files, lacks", [
    ((), "no rollouts.csv (campaign) and no trace.csv with result.json (rollout)"),
    (("trace.csv",), "needs result.json beside trace.csv"),
])
def test_report_refuses_a_directory_that_is_no_run(tmp_path, files, lacks):
    for name in files:
        (tmp_path / name).write_text("t\n0\n")
    before = sorted(tmp_path.iterdir())
    with pytest.raises(ConfigError) as error:
        validate_run(report_config(tmp_path))
    assert str(error.value).startswith(f"task.run={tmp_path}: ")
    assert lacks in str(error.value)
    assert sorted(tmp_path.iterdir()) == before


@pytest.mark.slow
def test_command_line_refuses_an_empty_directory_in_one_line(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    done = morti_lab_command(None, "task=report", f"task.run={empty}",
                             f"hydra.run.dir={tmp_path / 'hydra'}", timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0
    assert str(empty) in done.stderr and "no rollouts.csv" in done.stderr
    assert list(empty.iterdir()) == []
    assert not (tmp_path / "hydra").exists()


@pytest.mark.slow
def test_report_of_a_real_campaign_reruns_its_best_rollout(tmp_path):
    """A two-rollout MuJoCo campaign near the paper's optimum, then its report: the best rollout
    is re-run with the stored config and reproduces the campaign's cost."""
    overrides = ["task=campaign", "task.rollouts=2", "task.initial_random=2",
                 "rollout.entrainment_s=1.0", "rollout.evaluation_s=1.0", "executor=serial"]
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    with open_dict(cfg):
        cfg.task.space = {"hip_amplitude": [15.0, 17.0]}
    campaign_dir = tmp_path / "campaign"
    run_task(cfg, campaign_dir)
    run_task(report_config(campaign_dir), tmp_path / "hydra")
    rollouts = pd.read_csv(campaign_dir / "rollouts.csv")
    best = campaign_plots.best_row(rollouts)
    assert best is not None, "both rollouts near the paper's optimum failed"
    rerun = RolloutResult.from_json(campaign_dir / "best_rollout" / "result.json")
    assert rerun.cost == pytest.approx(float(best["cost"]), rel=1e-6)
    assert rerun.params["hip_amplitude"] == pytest.approx(float(best["hip_amplitude"]))
    links = linked_files((campaign_dir / "report.md").read_text())
    assert all((campaign_dir / link).exists() for link in links)
    assert {"fig5a_reward.png", "fig4a_cpg_trajectories.png", "figS3_footfall.png"} <= set(links)
