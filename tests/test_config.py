"""Bad configs fail at composition time with one line naming the key: misspelt keys (with
"did you mean"), wrong types, out-of-range values, missing values (???) and unknown plugin names;
checked through validate_run, through the pre-flight check, and through the command line."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from conftest import compose_run, morti_lab_command

from morti_lab.cli_checks import preflight
from morti_lab.config import ConfigError
from morti_lab.run_spec import validate_run

# (overrides that compose, text the message must contain)
COMPOSED = [
    (
        ["+params.hip_amplitud=3"],
        "params.hip_amplitud=3: unknown key (did you mean 'hip_amplitude'?)",
    ),
    (["params.frequency=fast"], "params.frequency=fast: must be a number"),
    (["params.frequency=9"], "params.frequency=9.0: must lie in [0.05, 5]"),
    (["params.duty_factor_hind=1.2"], "params.duty_factor_hind=1.2: must lie in [0.05, 0.95]"),
    (["params.frequency=???"], "params.frequency=???: missing value"),
    (["task.name=cpgg"], "task.name=cpgg: unknown task (did you mean 'cpg'?); available:"),
    (["+reflexes.ltdd.enabled=true"], "reflexes=ltdd: unknown reflex (did you mean 'ltd'?)"),
    (["reflexes.ltd.decay=1.5"], "reflexes.ltd.decay=1.5: must lie in [0, 1]"),
    (
        ["+reflexes.eto.retime=false"],
        "reflexes.eto.retime=False: unknown key (did you mean 'retime_knee'?)",
    ),
    (["reflexes.etd.disable_hip=3"], "reflexes.etd.disable_hip=3: must be true or false"),
    (["control.hip_pid.kp=-2"], "control.hip_pid.kp=-2.0: must lie in [0, inf]"),
    (["+control.knee_pid.kpp=2"], "control.knee_pid.kpp=2: unknown key (did you mean 'kp'?)"),
    (["control.smoothing.frequency=???"], "control.smoothing.frequency=???: missing value"),
    (["gait.phase_offsets=[0,0.5]"], "gait.phase_offsets=[0.0, 0.5]: must list 4 values"),
    (["task.duration=abc"], "task.duration=abc: must be a number"),
    (
        ["optimizer.failures=worst", "cost.failure_penalty=50"],
        "optimizer.failure_cost=100.0: must equal cost.failure_penalty (50)",
    ),
    (
        ["optimizer=skopt_gp_safe", "cost.failure_penalty=50"],
        "optimizer.failure_cost=100.0: must equal cost.failure_penalty (50) with "
        "optimizer=skopt_gp_safe",
    ),
    (
        ["optimizer=tpe_constrained", "cost.failure_penalty=50"],
        "optimizer.failure_cost=100.0: must equal cost.failure_penalty (50) with "
        "optimizer.constraints=[fall]",
    ),
]

# (command-line overrides, text the message must contain): Hydra cannot compose these.
CLI_ONLY = [
    (
        ["params.hip_amplitud=3"],
        "params.hip_amplitud=3: unknown key (did you mean 'hip_amplitude'?)",
    ),
    (["gait=trott"], "gait=trott: unknown choice (did you mean 'trot'?); available: bound, "),
    (["reflexes=no_ltdd"], "reflexes=no_ltdd: unknown choice (did you mean 'no_ltd'?)"),
    (["control.hip_pid.kpp=2"], "control.hip_pid.kpp=2: unknown key (did you mean 'kp'?)"),
]


def composed(overrides: list[str]):
    return compose_run("task=cpg", *overrides)


def test_the_default_cpg_run_validates() -> None:
    spec = validate_run(composed([]))
    assert spec.task.name == "cpg"
    assert set(spec.reflexes) == {"ltd", "etd", "eto", "lto"}


@pytest.mark.parametrize(
    ("choice", "enabled"),
    [
        ("all", {"ltd", "etd", "eto", "lto"}),
        ("none", set()),
        ("no_ltd", {"etd", "eto", "lto"}),
        ("no_etd", {"ltd", "eto", "lto"}),
        ("no_eto", {"ltd", "etd", "lto"}),
        ("no_lto", {"ltd", "etd", "eto"}),
        ("ltd", {"ltd"}),
        ("[ltd,eto]", {"ltd", "eto"}),
    ],
)
def test_reflex_choices(choice: str, enabled: set[str]) -> None:
    assert set(validate_run(composed([f"reflexes={choice}"])).reflexes) == enabled


def test_the_default_optimiser_tells_falls_at_the_worst_walking_cost_on_log1p() -> None:
    """The campaign's default is skopt_gp with the two cost-model options; skopt_gp itself keeps
    gp_minimize's (the penalty, the cost as it is), with every other option the same."""
    default = validate_run(composed([])).optimizer.options
    paper = validate_run(composed(["optimizer=skopt_gp"])).optimizer.options
    assert (default.failures, default.cost_transform) == ("worst", "log1p")
    assert (paper.failures, paper.cost_transform) == ("penalty", "none")
    assert replace(default, failures="penalty", cost_transform="none") == paper


@pytest.mark.slow
def test_reflex_options_reach_the_reflexes() -> None:
    spec = validate_run(composed(["reflexes.ltd.decay=0.9", "reflexes.etd.extra_knee_flexion=8"]))
    assert spec.reflexes["ltd"].options.decay == 0.9
    assert spec.reflexes["etd"].options.extra_knee_flexion == 8.0


@pytest.mark.parametrize(("overrides", "message"), COMPOSED)
def test_validate_run_names_the_bad_key(overrides: list[str], message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        validate_run(composed(overrides))
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize(("overrides", "message"), CLI_ONLY + COMPOSED[1:6])
def test_preflight_names_the_bad_key(overrides: list[str], message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        preflight("morti_lab.conf", ["task=cpg", *overrides])
    assert message in str(caught.value)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        CLI_ONLY[0],
        CLI_ONLY[1],
        COMPOSED[1],
        COMPOSED[2],
        COMPOSED[4],
        COMPOSED[6],
    ],
)
def test_command_line_fails_with_one_line_and_no_run_directory(
    overrides: list[str], message: str, tmp_path: Path
) -> None:
    run_dir = tmp_path / "run"
    result = morti_lab_command(tmp_path, "task=cpg", *overrides, f"hydra.run.dir={run_dir}",
                               timeout=120)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2
    assert len(lines) == 1 and lines[0].startswith("morti-lab: error: "), result.stderr
    assert message in result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    assert not run_dir.exists()


@pytest.mark.slow
def test_command_line_cpg_run_writes_its_trace(tmp_path: Path) -> None:
    import pandas as pd

    from morti_lab import LEGS

    run_dir = tmp_path / "run"
    result = morti_lab_command(tmp_path, "task=cpg", "task.duration=2", "gait=bound",
                               "params.duty_factor_front=0.4", f"hydra.run.dir={run_dir}",
                               timeout=120)
    assert result.returncode == 0, result.stderr
    assert "phase-lock error" in result.stdout
    frame = pd.read_csv(run_dir / "cpg_trace.csv")
    columns = ("phase", "hip_des", "knee_des", "hip_current", "knee_current")
    expected = ["t", *(f"{c}_{leg}" for c in columns for leg in LEGS)]
    assert list(frame.columns) == expected
    assert len(frame) == 1000
    assert frame["t"].iloc[-1] == pytest.approx(2.0)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("params.hip_amplitude=nan", "params.hip_amplitude=nan: must be a finite number"),
        ("control.hip_pid.kp=inf", "control.hip_pid.kp=inf: must be a finite number"),
        ("cost.failure_penalty=-inf", "cost.failure_penalty=-inf: must be a finite number"),
    ],
)
def test_a_non_finite_number_anywhere_is_refused(override: str, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        preflight("morti_lab.conf", ["task=rollout", override])
    assert message in str(caught.value)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such file"),
        ("root:x:0:0:root:/root:/bin/bash\n", "not a mapping of params.* names to values"),
        ("{unclosed", "not a YAML file of parameters"),
        ("knee_phas_shift: 0.1\n", "unknown parameter 'knee_phas_shift' (did you mean"),
        ("hip_amplitude: .nan\n", "hip_amplitude is not a finite number"),
        ("hip_amplitude: secret\n", "hip_amplitude is not a finite number"),
        ("hip_amplitude: 90\n", "params.hip_amplitude=90.0: must lie in [0, 45]"),
    ],
)
@pytest.mark.parametrize("task", ["rollout", "parity", "calibrate"])
@pytest.mark.slow
def test_a_bad_params_file_is_refused_naming_only_the_file_and_key(
    tmp_path: Path, content: str | None, message: str, task: str
) -> None:
    path = tmp_path / "best_params.yaml"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ConfigError) as caught:
        preflight("morti_lab.conf", [f"task={task}", f"task.params_file={path}"])
    text = str(caught.value)
    assert text.startswith(f"task.params_file={path}: ") and message in text
    assert "\n" not in text and "root:x" not in text and "secret" not in text
