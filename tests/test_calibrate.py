"""task=calibrate: free keys and totals, targets, one-line errors before any rollout, and the
recovery of a parameter from a synthetic target made by the same model."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import pytest
import yaml
from conftest import morti_lab_command
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from morti_lab.calibration.free_keys import CalibrationConfig, apply_free, check_against
from morti_lab.calibration.target import load_target
from morti_lab.cli_checks import preflight
from morti_lab.config import ConfigError, to_container
from morti_lab.results.result import RolloutResult
from morti_lab.tasks.calibrate import calibration_report

SHORT = ["rollout.entrainment_s=3", "rollout.evaluation_s=2"]
PAPER_TERMS = {
    "distance": 1.67, "pitch": 0.80, "feedback": 0.13, "contact": 0.03, "periodicity": 0.0
}
"""Weighted terms of the paper's simulated optimum (Results)."""


def composed(*overrides: str) -> dict:
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="morti_lab.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=["task=calibrate", *overrides])
    GlobalHydra.instance().clear()
    return {k: v for k, v in to_container(cfg).items() if k != "hydra"}


def morti_lab(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return morti_lab_command(tmp_path, *args)


def write_calibration(root: Path, free: dict, totals: dict | None = None) -> Path:
    """A ``calibration=test`` config under ``root/conf`` (for ``hydra.searchpath``)."""
    folder = root / "conf" / "calibration"
    folder.mkdir(parents=True)
    (folder / "test.yaml").write_text(yaml.safe_dump({"free": free, "totals": totals or {}}))
    return root / "conf"


# --- free keys and totals ----------------------------------------------------------------------


def test_the_shipped_calibration_frees_only_keys_outside_table_s1():
    run = composed()
    calibration = CalibrationConfig.from_config(run["calibration"])
    check_against(calibration, run)
    assert calibration.free and all(free.why for free in calibration.free.values())
    assert "robot.body.length" not in calibration.free


def test_free_values_keep_table_s1_totals():
    run = composed()
    calibration = CalibrationConfig.from_config(run["calibration"])
    updated = apply_free(calibration, run, {"robot.leg.femur_mass": 0.2})
    leg, body = updated["robot"]["leg"], updated["robot"]["body"]
    assert leg["femur_mass"] == 0.2
    total = body["mass"] + 4 * (leg["femur_mass"] + leg["shank_mass"] + leg["foot_mass"])
    assert total == pytest.approx(3.6)
    added = 0.2 - run["robot"]["leg"]["femur_mass"]
    assert body["mass"] == pytest.approx(run["robot"]["body"]["mass"] - 4 * added)
    assert run["robot"]["leg"]["femur_mass"] != 0.2  # the run itself is untouched


def test_a_length_change_is_taken_up_by_the_absorbing_key():
    run = composed()
    free = {"robot.leg.femur_length": {"range": [0.1, 0.16], "why": "test"}}
    calibration = CalibrationConfig.from_config(
        {"free": free, "totals": {"leg_length": "robot.leg.foot_length"}}
    )
    leg = apply_free(calibration, run, {"robot.leg.femur_length": 0.14})["robot"]["leg"]
    assert leg["femur_length"] + leg["shank_length"] + leg["foot_length"] == pytest.approx(0.408)


def test_an_absorbing_key_out_of_its_range_makes_the_point_infeasible():
    run = composed()
    calibration = CalibrationConfig.from_config(run["calibration"])
    run["robot"]["body"]["mass"] = 0.1  # 4 × 0.05 kg more leg mass would leave the body < 0
    with pytest.raises(ValueError, match="infeasible robot: robot.body.mass"):
        apply_free(calibration, run, {"robot.leg.femur_mass": 0.2})


@pytest.mark.parametrize(
    ("free", "totals", "message"),
    [
        (
            {"robot.leg.femur_angel": {"range": [10, 20], "why": "x"}},
            {},
            "calibration.free.robot.leg.femur_angel=robot.leg.femur_angel: robot.leg has no key "
            "'femur_angel' (did you mean 'femur_angle'?)",
        ),
        (
            {"robot.body.length": {"range": [0.3, 0.4], "why": "x"}},
            {},
            "given by Table S1: it is never free",
        ),
        (
            {"robot.body.mass": {"range": [2, 3], "why": "x"}},
            {"mass": "robot.body.mass"},
            "absorbs a total: it cannot also be free",
        ),
        (
            {"robot.leg.femur_angle": {"range": [10, 20], "why": "x"}},
            {"height": "robot.body.mass"},
            "calibration.totals.height=robot.body.mass: unknown total; the robot has: mass, "
            "leg_length",
        ),
        (
            {"control.hip_pid.kp": {"range": [10, 20], "why": "x"}},
            {},
            "must be a key of robot or backend",
        ),
        (
            {"robot.leg.femur_angle": {"range": [20, 10], "why": "x"}},
            {},
            "calibration.free.robot.leg.femur_angle.range",
        ),
        (
            {"robot.leg.femur_angle": {"range": [10, 20]}},
            {},
            "give a one-line reason the key is free",
        ),
        ({}, {}, "calibration.free={}: name at least one robot.* key"),
    ],
)
def test_bad_free_keys_fail_before_any_rollout(tmp_path, free, totals, message):
    conf = write_calibration(tmp_path, free, totals)
    run_dir = tmp_path / "run"
    with pytest.raises(ConfigError) as caught:
        preflight(
            "morti_lab.conf",
            [
                f"hydra.searchpath=[file://{conf}]",
                "task=calibrate",
                "calibration=test",
                f"hydra.run.dir={run_dir}",
            ],
        )
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)
    assert not run_dir.exists()


# --- targets -----------------------------------------------------------------------------------


def test_the_paper_target_wants_the_weighted_terms_of_its_optimum():
    target = load_target("paper")
    assert target.wanted == {f"term_{k}": v for k, v in PAPER_TERMS.items()}
    assert sum(target.wanted.values()) == pytest.approx(2.63)
    # Within 25 % or 0.1, whichever is larger: the goal of docs/robot.md.
    assert target.tolerance("term_distance") == pytest.approx(0.25 * 1.67)
    assert target.tolerance("term_contact") == pytest.approx(0.1)
    met = {f"term_{k}": v * 1.2 for k, v in PAPER_TERMS.items()}
    assert max(target.errors(met).values()) <= 1.0
    assert target.errors({**met, "term_pitch": 1.2})["term_pitch"] == pytest.approx(2.0)
    assert target.error({}) == math.inf


def test_the_report_says_which_features_are_met(tmp_path):
    run = composed()
    target = load_target("paper")
    terms = {**PAPER_TERMS, "pitch": 1.3}
    result = RolloutResult(
        cost=1.0,
        terms=terms,
        raw_terms={},
        failed=False,
        fell_at_s=None,
        distance_m=3.0,
        normalized_torque=1.0,
        reflex_activity={},
        params={},
        sim_time_s=20.0,
        wall_time_s=1.0,
        x_body_m=5.4,
    )
    point = {"robot.leg.femur_angle": 17.0}
    fitted = apply_free(CalibrationConfig.from_config(run["calibration"]), run, point)
    report = calibration_report(target, result, None, fitted, run, point)
    assert report["features"]["term_pitch"]["met"] is False
    assert report["features"]["term_distance"]["met"] is True
    angle = report["fitted"]["robot.leg.femur_angle"]
    assert angle == {"value": 17.0, "was": run["robot"]["leg"]["femur_angle"]}
    assert "robot.body.mass" in report["fitted"]  # the absorbing keys are reported too


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: d / "missing", "no such run directory (or a declared target: 'paper'"),
        (lambda d: d, "not a rollout run directory (no result.json)"),
        (lambda d: (d / "result.json").write_text("{not json") and d, "not readable JSON"),
        (
            lambda d: (d / "result.json").write_text('{"failed": true, "terms": {}}') and d,
            "the recorded rollout failed; it is no target",
        ),
        (
            lambda d: (
                (d / "result.json").write_text('{"failed": false, "terms": {"pitch": null}}') and d
            ),
            "no finite value for term_pitch",
        ),
    ],
)
@pytest.mark.slow
def test_bad_targets_fail_with_one_line_before_any_rollout(tmp_path, make, message):
    target = make(tmp_path)
    result = morti_lab(
        tmp_path, "task=calibrate", f"task.target={target}", f"hydra.run.dir={tmp_path / 'run'}"
    )
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert message in result.stderr and "task.target=" in result.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_a_target_recorded_on_pybullet_loads_with_its_trace_features(tmp_path):
    pytest.importorskip("pybullet")
    recorded = tmp_path / "pybullet"
    done = morti_lab(
        tmp_path,
        "task=rollout",
        "backend=pybullet",
        "rollout.entrainment_s=2",
        "rollout.evaluation_s=2",
        f"hydra.run.dir={recorded}",
    )
    assert done.returncode == 0, done.stderr
    target = load_target(str(recorded), entrainment_s=2.0)
    result = json.loads((recorded / "result.json").read_text())
    assert target.wanted["x_body_m"] == pytest.approx(result["x_body_m"])
    assert target.wanted["term_distance"] == pytest.approx(result["terms"]["distance"])
    assert {"mean_height_m", "mean_pitch_deg", "duty_FL", "duty_HR"} <= set(target.wanted)
    assert 0.2 < target.wanted["mean_height_m"] < 0.45


# --- the whole task ----------------------------------------------------------------------------


@pytest.mark.slow
def test_calibration_recovers_a_parameter_from_a_synthetic_target(tmp_path):
    """A target made by the same model with the femur angle at 17.5°; the calibration, free in
    [12°, 22°] only, finds it back from the trace features and terms."""
    truth = 17.5
    recorded = tmp_path / "target"
    done = morti_lab(
        tmp_path,
        "task=rollout",
        *SHORT,
        f"robot.leg.femur_angle={truth}",
        f"hydra.run.dir={recorded}",
    )
    assert done.returncode == 0, done.stderr
    conf = write_calibration(
        tmp_path, {"robot.leg.femur_angle": {"range": [12.0, 22.0], "why": "the test's unknown"}}
    )
    run_dir = tmp_path / "calibration"
    done = morti_lab(
        tmp_path,
        f"hydra.searchpath=[file://{conf}]",
        "task=calibrate",
        "calibration=test",
        f"task.target={recorded}",
        *SHORT,
        "task.rollouts=14",
        "task.initial_random=5",
        "executor=serial",
        f"hydra.run.dir={run_dir}",
    )
    assert done.returncode == 0, done.stderr
    report = json.loads((run_dir / "calibration.json").read_text())
    fitted = report["fitted"]["robot.leg.femur_angle"]["value"]
    assert fitted == pytest.approx(truth, abs=1.0)
    assert report["features"]["mean_height_m"]["met"]
    assert report["n_rollouts"] == 14 and (run_dir / "rollouts.csv").is_file()
    robot = yaml.safe_load((run_dir / "conf" / "robot" / "calibrated.yaml").read_text())
    assert robot["name"] == "morti" and robot["leg"]["femur_angle"] == pytest.approx(fitted)
    # The fitted robot is a Hydra choice through the run's own search path, and replays the
    # calibration's best rollout.
    replay = tmp_path / "replay"
    done = morti_lab(
        tmp_path,
        f"hydra.searchpath=[file://{run_dir / 'conf'}]",
        "robot=calibrated",
        "task=rollout",
        *SHORT,
        f"hydra.run.dir={replay}",
    )
    assert done.returncode == 0, done.stderr
    replayed = json.loads((replay / "result.json").read_text())
    assert replayed["x_body_m"] == pytest.approx(report["features"]["x_body_m"]["achieved"])


@pytest.mark.slow
def test_a_stopped_calibration_resumes_to_its_budget(tmp_path):
    run_dir = tmp_path / "calibration"
    short = ["rollout.entrainment_s=1", "rollout.evaluation_s=1", "executor=serial"]
    done = morti_lab(
        tmp_path,
        "task=calibrate",
        *short,
        "task.rollouts=4",
        "task.initial_random=2",
        f"hydra.run.dir={run_dir}",
    )
    assert done.returncode == 0, done.stderr
    journal = run_dir / "rollouts.csv"
    lines = journal.read_text().splitlines(keepends=True)
    first_two = lines[:3]  # the header and two rows, as if stopped after the second rollout
    journal.write_text("".join(first_two))
    (run_dir / "calibration.json").unlink()
    done = morti_lab(tmp_path, "task=calibrate", f"task.resume={run_dir}")
    assert done.returncode == 0, done.stderr
    rows = journal.read_text().splitlines()
    assert len(rows) == 5 and rows[:3] == [line.rstrip("\n") for line in first_two]
    report = json.loads((run_dir / "calibration.json").read_text())
    assert report["n_rollouts"] == 4 and report["resumed_rows"] == 2
    assert "robot.leg.femur_angle" in rows[0]
