"""The hardware twin: the declared target ``paper_hardware`` (its terms, sds, weights and
parameters read from config), a fit of the rig's non-idealities on a tiny budget, the robot
``morti_rig`` (Morti plus ``rig.*`` only) and ``experiment=paper_hardware``."""

from __future__ import annotations

import json

import pytest
import yaml
from conftest import morti_lab_command, plain_run

from morti_lab.calibration.free_keys import CalibrationConfig, apply_free, check_against
from morti_lab.calibration.target import declared_targets, load_target
from morti_lab.config import ConfigError
from morti_lab.run_spec import validate_run
from morti_lab.tasks.calibrate import with_target

HARDWARE_TERMS = {  # III-F, Fig. 5b: the weighted terms of the 10 hardware rollouts, mean and sd
    "distance": (2.13, 0.36),
    "feedback": (0.43, 0.06),
    "pitch": (0.85, 0.22),
    "periodicity": (0.15, 0.33),
    "contact": (0.12, 0.09),
}
HARDWARE_PARAMS = {  # Table S6's hardware column, the knee phase shift read as 0.08
    "hip_offset": -0.45,
    "hip_amplitude": 15.0,
    "knee_amplitude": 30.0,
    "knee_phase_shift": 0.08,
    "overswing": 0.11,
    "duty_factor_front": 0.55,
    "duty_factor_hind": 0.55,
}


# --- the target ---------------------------------------------------------------------------------


def test_the_hardware_target_wants_the_papers_hardware_terms_within_their_sds():
    target = load_target("paper_hardware")
    assert target.wanted == {f"term_{k}": mean for k, (mean, _) in HARDWARE_TERMS.items()}
    for name, (mean, sd) in HARDWARE_TERMS.items():
        assert target.tolerance(f"term_{name}") == pytest.approx(sd)
        assert target.errors({f"term_{name}": mean + sd})[f"term_{name}"] == pytest.approx(1.0)
    assert set(target.weights.values()) == {1.0} and target.seeds == 2


def test_weights_and_features_come_from_the_config():
    run = plain_run(
        "task=calibrate",
        "task.target=paper_hardware",
        "+task.targets.paper_hardware.weights.term_contact=0.5",
        "task.targets.paper_hardware.features.term_pitch.mean=0.9",
    )
    target = load_target("paper_hardware", None, 10.0, declared_targets(run["task"]["targets"]))
    assert target.weights["term_contact"] == 0.5 and target.weights["term_pitch"] == 1.0
    assert target.wanted["term_pitch"] == 0.9
    # task.weights override the target's own
    over = load_target("paper_hardware", {"term_contact": 2.0}, 10.0,
                       declared_targets(run["task"]["targets"]))
    assert over.weights["term_contact"] == 2.0


def test_a_declared_target_of_the_command_line_is_a_target_like_the_shipped_ones():
    run = plain_run(
        "task=calibrate",
        "task.target=mine",
        "+task.targets.mine={about: a test, features: {term_pitch: {mean: 1.0, sd: 0.1}}}",
    )
    spec = validate_run(run)
    assert spec.task.options.target == "mine"
    assert with_target(run) == run  # no params, no calibration: the run's own
    assert load_target("mine", None, 10.0, declared_targets(run["task"]["targets"])).sd == {
        "term_pitch": 0.1
    }


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("task.targets.paper_hardware.features.term_pitch.sd=0", "sd > 0"),
        ("+task.targets.paper_hardware.weights.term_bogus=1", "name its features only"),
        ("task.targets.paper_hardware.calibration=nope", "no such option of the calibration"),
    ],
)
def test_a_malformed_declared_target_fails_at_composition(override, message):
    run = plain_run("task=calibrate", "task.target=paper_hardware", override)
    with pytest.raises(ConfigError) as caught:
        validate_run(run)
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_the_hardware_target_fits_the_rig_at_table_s6_hardware_parameters():
    run = plain_run("task=calibrate", "task.target=paper_hardware")
    fitted = with_target(run)
    assert {k: fitted["params"][k] for k in HARDWARE_PARAMS} == HARDWARE_PARAMS
    calibration = CalibrationConfig.from_config(fitted["calibration"])
    check_against(calibration, fitted)
    assert calibration.free and all(key.startswith("robot.rig.") for key in calibration.free)
    assert not calibration.totals  # the ideal model stays as it is
    # latencies are whole ticks: the optimiser's float is rounded
    point = {key: free.range[0] for key, free in calibration.free.items()}
    point["robot.rig.sensor_latency_ticks"] = 1.4
    applied = apply_free(calibration, fitted, point)
    assert applied["robot"]["rig"]["sensor_latency_ticks"] == 1
    assert isinstance(applied["robot"]["rig"]["sensor_latency_ticks"], int)
    rest = {k: v for k, v in applied["robot"].items() if k != "rig"}
    assert rest == {k: v for k, v in run["robot"].items() if k != "rig"}


@pytest.mark.slow
def test_a_tiny_hardware_calibration_writes_its_results(tmp_path):
    run_dir = tmp_path / "calibration"
    done = morti_lab_command(
        tmp_path, "task=calibrate", "task.target=paper_hardware", "task.rollouts=2",
        "task.initial_random=2", "rollout.entrainment_s=1", "rollout.evaluation_s=1",
        "executor=serial", f"hydra.run.dir={run_dir}")
    assert done.returncode == 0, done.stderr
    report = json.loads((run_dir / "calibration.json").read_text())
    assert report["target"] == "paper_hardware" and report["n_rollouts"] == 2
    assert set(report["features"]) == {f"term_{k}" for k in HARDWARE_TERMS}
    assert all(key.startswith("robot.rig.") for key in report["fitted"])
    robot = yaml.safe_load((run_dir / "conf" / "robot" / "calibrated.yaml").read_text())
    for key, fitted in report["fitted"].items():
        assert robot["rig"][key.removeprefix("robot.rig.")] == pytest.approx(fitted["value"])


# --- morti_rig and experiment=paper_hardware ---------------------------------------------


def test_morti_rig_is_morti_with_only_its_rig_changed():
    morti = plain_run("task=rollout", "robot=morti")
    rig = plain_run("task=rollout", "robot=morti_rig")
    validate_run(rig)
    assert {k: v for k, v in rig["robot"].items() if k != "rig"} == {
        k: v for k, v in morti["robot"].items() if k != "rig"
    }
    changed = {k for k, v in rig["robot"]["rig"].items() if v != morti["robot"]["rig"][k]}
    free = plain_run("calibration=rig")["calibration"]["free"]
    assert changed and changed <= {key.removeprefix("robot.rig.") for key in free}
    assert {k: rig["params"][k] for k in morti["params"]} == morti["params"]


def test_the_paper_hardware_experiment_is_morti_rig_at_table_s6_hardware_parameters():
    run = plain_run("experiment=paper_hardware")
    validate_run(run)
    assert run["task"]["name"] == "rollout" and run["task"]["seeds"] == list(range(10))
    assert run["robot"] == plain_run("task=rollout", "robot=morti_rig")["robot"]
    assert {k: run["params"][k] for k in HARDWARE_PARAMS} == HARDWARE_PARAMS
    assert run["params"]["frequency"] == 1.0
    declared = declared_targets()["paper_hardware"].params
    assert declared == HARDWARE_PARAMS  # the experiment and the target agree


def test_the_seeds_of_paper_hardware_draw_other_contact_losses():
    from morti_lab.run_spec import random_inputs

    spec = validate_run(plain_run("experiment=paper_hardware"))
    assert "robot.rig.contact_loss_rate_hz" in random_inputs(spec)


def test_table_s6s_printed_hardware_knee_shift_is_no_cpg():
    """0.8 rad, as printed, leaves the knee no room to flex and extend (docs/sim2real.md)."""
    run = plain_run("experiment=paper_hardware", "params.knee_phase_shift=0.8")
    with pytest.raises(ConfigError, match="no room to flex and extend"):
        validate_run(run)
