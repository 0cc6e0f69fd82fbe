"""Checks of the sweeper's keys and search space: every bad value is one line that names the
key and what is allowed, raised before any trial (and, through the example app, instead of a
stack of Hydra's instantiate errors)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from hydra.errors import InstantiationException
from hydra_plugins.morti_sweeper._checks import check_options, search_space_of
from hydra_plugins.morti_sweeper.config import MortiSweeperConf
from hydra_plugins.morti_sweeper.morti_sweeper import MortiSweeper
from sweep_runner import EXAMPLES, example, sweep_in_process

from morti_lab.config import ConfigError


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"n_trials": -1}, "hydra.sweeper.n_trials=-1: must lie in [1, inf]"),
        ({"n_trials": "abc"}, "hydra.sweeper.n_trials=abc: must be an integer"),
        ({"n_trials": True}, "hydra.sweeper.n_trials=True: must be an integer"),
        ({"n_jobs": 0}, "hydra.sweeper.n_jobs=0: must lie in [1, inf]"),
        ({"n_jobs": 1.5}, "hydra.sweeper.n_jobs=1.5: must be an integer"),
        ({"batch_size": 0}, "hydra.sweeper.batch_size=0: must lie in [1, inf]"),
        ({"seed": -3}, "hydra.sweeper.seed=-3: must lie in [0, 4294967295]"),
        ({"seed": 2**32}, "hydra.sweeper.seed=4294967296: must lie in [0, 4294967295]"),
        ({"initial_random": -1}, "hydra.sweeper.initial_random=-1: must lie in [0, inf]"),
        ({"max_failure_rate": 2}, "hydra.sweeper.max_failure_rate=2.0: must lie in [0, 1]"),
        ({"max_failure_rate": "x"}, "hydra.sweeper.max_failure_rate=x: must be a number"),
        ({"n_trails": 3}, "hydra.sweeper.n_trails=3: unknown key (did you mean 'n_trials'?)"),
        ({"direction": "maximise"}, "direction=maximise: must be minimize or maximize (did you"),
        ({"direction": []}, "hydra.sweeper.direction=[]: must be minimize or maximize"),
        ({"optimizer": "tpee"}, "hydra.sweeper.optimizer=tpee: unknown optimizer (did you mean"),
        ({"optimizer": 3}, "hydra.sweeper.optimizer=3: must be a string"),
        ({"optimizer_options": {"n_pointz": 3}}, "optimizer_options.n_pointz=3: unknown key"),
        ({"optimizer_options": {"n_points": "many"}}, "n_points=many: must be an integer"),
        ({"optimizer_options": {"name": "tpe"}}, "name=tpe: set hydra.sweeper.optimizer instead"),
        ({"optimizer_options": [1]}, "hydra.sweeper.optimizer_options=[1]: must be a mapping"),
        ({"storage": "sweep.db"}, "hydra.sweeper.storage=sweep.db: must be an Optuna storage URL"),
        ({"study_name": 3}, "hydra.sweeper.study_name=3: must be a string"),
        ({"params": {"x": "tag(log, interval(0, 1))"}}, "params.x=tag(log, interval(0, 1)): tag"),
        ({"params": {"x": "interval(2, 1)"}}, "params.x=interval(2, 1): interval(a, b) needs a <"),
        ({"params": {"x": "int(interval(3, 1))"}}, "int(interval(a, b)) needs a <= b"),
        ({"params": {"x": "interval(0,"}}, "params.x=interval(0,: not a sweep expression"),
        ({"params": {"x": "range(5, 1)"}}, "params.x=range(5, 1): the sweep lists no values"),
        ({"custom_search_space": "nosuch.f"}, "custom_search_space=nosuch.f: must be the dotted"),
        ({"custom_search_space": "os.sep"}, "must be the dotted path of a function f(cfg, trial)"),
    ],
)
def test_every_bad_key_is_one_line_naming_it(options: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError) as raised:
        check_options(options)
    assert message in str(raised.value) and "\n" not in str(raised.value)
    assert str(raised.value).startswith("hydra.sweeper.")


def test_related_keys_are_checked_together() -> None:
    with pytest.raises(ConfigError, match="batch_size=3: the former name of n_jobs, here 2"):
        check_options({"batch_size": 3, "n_jobs": 2})
    with pytest.raises(ConfigError, match="optimizer=skopt_gp: is single-objective; with 2"):
        check_options({"direction": ["minimize", "maximize"]})
    with pytest.raises(ConfigError, match="population_size=1: must lie in \\[2, inf\\]"):
        check_options({"optimizer": "nsga2", "optimizer_options": {"population_size": 1}})


def test_the_defaults_and_the_examples_keys_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(EXAMPLES))  # as when the example app runs
    defaults = check_options({"_target_": MortiSweeperConf._target_})
    assert (defaults.optimizer, defaults.n_trials, defaults.seed) == ("skopt_gp", 20, 0)
    checked = check_options(
        {
            "optimizer": "tpe",
            "direction": ["minimize", "maximize"],
            "storage": "sqlite:///sphere.db",
            "optimizer_options": {"n_ei_candidates": 12},
            "params": {"x": "range(-5.5, 5.5, step=0.5)", "y": "choice(-5, 0, 5)", "z": "1"},
            "custom_search_space": "custom_search_space.configure",
        }
    )
    assert checked.params is not None and checked.params["z"] == "1"


def test_the_search_space_is_checked_with_the_command_line() -> None:
    swept, fixed = search_space_of({"x": "interval(0, 1)"}, ["y=2"])
    assert [s.key for s in swept] == ["x"] and fixed == ["y=2"]
    with pytest.raises(ConfigError, match="hydra.sweeper.params=None: hydra/sweeper=morti needs"):
        search_space_of(None, ["y=2"])
    with pytest.raises(ConfigError, match="^y=tag\\(log, interval\\(-1, 1\\)\\): tag\\(log"):
        search_space_of(None, ["y=tag(log, interval(-1, 1))"])
    with pytest.raises(ConfigError, match="^hydra.sweeper.n_jobs=0: must lie in"):
        MortiSweeper.check_config({"n_jobs": 0}, ["x=interval(0, 1)"])
    MortiSweeper.check_config({"n_jobs": 2}, ["x=interval(0, 1)"])


def test_the_example_app_fails_with_the_key_before_any_job(tmp_path: Path) -> None:
    """Outside morti-lab, Hydra builds the sweeper: the error is the same line, nothing runs."""
    with pytest.raises(InstantiationException) as raised:
        sweep_in_process(
            "sphere", tmp_path / "sweep", example("sphere").sphere, "hydra.sweeper.n_trials=0"
        )
    assert isinstance(raised.value.__cause__, ConfigError)
    assert str(raised.value.__cause__) == "hydra.sweeper.n_trials=0: must lie in [1, inf]"
    assert not (tmp_path / "sweep").exists()
