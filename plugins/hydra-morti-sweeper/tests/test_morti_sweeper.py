"""The morti sweeper: discovery, Hydra sweep syntax as a search space, and real sweeps of the
example app in a subprocess into a temporary sweep directory."""

from __future__ import annotations

import math
from pathlib import Path

import optuna
import pytest
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.plugins import Plugins
from hydra.plugins.sweeper import Sweeper
from hydra_plugins.morti_sweeper._impl import optimizer_section
from hydra_plugins.morti_sweeper._space import search_space
from hydra_plugins.morti_sweeper.morti_sweeper import MortiSweeper
from sweep_runner import results, run_app


def test_discovery() -> None:
    assert MortiSweeper.__name__ in [p.__name__ for p in Plugins.instance().discover(Sweeper)]


@pytest.mark.parametrize(
    ("line", "kind", "low", "high"),
    [
        ("x=interval(1, 5)", "float", 1.0, 5.0),
        ("x=int(interval(1, 5))", "int", 1.0, 6.0),
        ("x=tag(log, interval(0.01, 1))", "log_float", math.log(0.01), 0.0),
        ("x=tag(log, int(interval(1, 100)))", "log_int", 0.0, math.log(101)),
        ("x=choice(a, b, c)", "choice", 0.0, 3.0),
        ("x=range(0, 10, 5)", "choice", 0.0, 2.0),
        ("x=1,2,3", "choice", 0.0, 3.0),
    ],
)
def test_sweep_syntax_becomes_one_real_dimension(line: str, kind: str, low: float, high: float):
    (swept,), fixed = search_space([line])
    assert (swept.key, swept.kind, fixed) == ("x", kind, [])
    assert swept.low == pytest.approx(low) and swept.high == pytest.approx(high)


def test_decoding_covers_every_value_and_stays_in_bounds() -> None:
    (integer,), _ = search_space(["n=int(interval(1, 3))"])
    assert [integer.decode(v)[0] for v in (1.0, 1.99, 2.0, 3.5, 4.0)] == [1, 1, 2, 3, 3]
    (choice,), _ = search_space(["gait=choice(trot, 'a b', true)"])
    decoded = [choice.decode(v) for v in (0.0, 1.5, 3.0)]
    assert [value for value, _ in decoded] == ["trot", "a b", True]
    parser = OverridesParser.create()
    assert [parser.parse_override(f"gait={text}").value() for _, text in decoded] == [
        "trot",
        "a b",
        True,
    ]
    (logscale,), _ = search_space(["lr=tag(log, interval(0.001, 0.1))"])
    assert logscale.decode(logscale.low)[0] == pytest.approx(0.001)
    assert logscale.decode(logscale.high)[0] == pytest.approx(0.1)


@pytest.mark.parametrize(
    ("line", "values"),
    [
        ("x=interval(-5, 5)", [-5.0, -0.3, 5.0]),
        ("x=int(interval(1, 3))", [1, 2, 3]),
        ("x=tag(log, interval(0.001, 0.1))", [0.001, 0.02, 0.1]),
        ("x=tag(log, int(interval(1, 100)))", [1, 7, 100]),
        ("x=choice(a, 2, true, [1, 2])", ["a", 2, True, "[1,2]"]),
    ],
)
def test_study_values_round_trip_and_are_accepted_by_the_study(line: str, values: list) -> None:
    """A recorded value encodes to a coordinate that decodes back to it (log scale: within
    rounding) and to the same override text; a study takes it as a trial's value of the key's
    distribution, so a resumed sweep can propose it again."""
    (swept,), _ = search_space([line])
    study = optuna.create_study()
    for value in values:
        recorded = swept.study_value(swept.encode(value))
        assert recorded == pytest.approx(value) and type(recorded) is type(value)
        assert swept.text(recorded) == swept.decode(swept.encode(recorded))[1]
        study.enqueue_trial({"x": recorded})
        assert study.ask({"x": swept.distribution()}).params["x"] == recorded


def test_the_canonical_sweep_ignores_spelling() -> None:
    spellings = ["x=interval(-5,5)", "x=interval(-5.0, 5.0)"]
    assert len({search_space([line])[0][0].describe() for line in spellings}) == 1
    (log_int,), _ = search_space(["n=tag(log, int(interval(1, 8)))"])
    assert log_int.describe() == "tag(log, int(interval(1, 8)))"


def test_fixed_overrides_pass_through_and_later_lines_win() -> None:
    swept, fixed = search_space(["x=interval(0, 1)", "y=3", "x=interval(2, 4)", "+z=a"])
    assert [(s.key, s.low, s.high) for s in swept] == [("x", 2.0, 4.0)]
    assert fixed == ["y=3", "+z=a"]


def test_optimizer_starts_from_the_morti_lab_preset() -> None:
    from importlib.resources import files

    import yaml

    preset = yaml.safe_load(files("morti_lab.conf").joinpath("optimizer/skopt_gp.yaml").read_text())
    section = optimizer_section("skopt_gp", {"n_points": 300})
    assert section.name == "skopt_gp"
    assert section.options.n_points == 300 != preset["n_points"]  # the override wins
    # the rest comes from morti-lab's preset, not from the schema or gp_minimize
    assert section.options.hyperparameter_refit_every == preset["hyperparameter_refit_every"] != 1


@pytest.mark.slow
def test_example_sweep_finds_the_minimum(tmp_path: Path) -> None:
    """y and shift fixed on the command line: the GP searches x alone, (x - 2)^2 + 0."""
    result = run_app(
        "quadratic",
        tmp_path,
        "hydra.sweeper.optimizer=skopt_gp",
        "y=-1",
        "shift=false",
        "hydra.sweeper.n_trials=12",
        "hydra.sweeper.initial_random=4",
    )
    assert result.returncode == 0, result.stderr
    returned = results(tmp_path)
    assert returned.name == "morti" and returned.n_trials == 12
    assert list(returned.best_params) == ["x"]
    assert abs(returned.best_params.x - 2.0) < 0.25 and returned.best_value < 0.05
    assert sorted(int(p.name) for p in tmp_path.iterdir() if p.name.isdigit()) == list(range(12))


@pytest.mark.slow
def test_a_failed_job_stops_the_sweep_unless_tolerated(tmp_path: Path) -> None:
    stopped = run_app("quadratic", tmp_path / "a", "hydra.sweeper.n_trials=3", "x=abc")
    assert stopped.returncode == 1  # the job's own error, not a crash of the sweeper
    assert "TypeError: unsupported operand type(s) for -: 'str' and 'float'" in stopped.stderr
    tolerated = run_app(
        "quadratic",
        tmp_path / "b",
        "hydra.sweeper.n_trials=3",
        "hydra.sweeper.max_failure_rate=1.0",
        "x=abc",
    )
    assert tolerated.returncode == 0, tolerated.stderr
    returned = results(tmp_path / "b")
    assert returned.best_value is None and returned.n_trials == 3
