"""Plugins from outside: an entry point of the ``morti_lab.plugins`` group is called once and
its gait becomes a Hydra choice, a broken one is reported and skipped, a third party's cost term
is checked and weighted, and ``task=plugins`` lists where each plugin comes from (in process);
then the example distribution in plugins/ is installed with pip into a temporary folder, and
morti-lab finds its gait, cost term and reflex through the entry point."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import compose_run, morti_lab_command, pip_install_into, require
from hydra.core.config_store import ConfigStore
from test_costs import ENTRAINMENT, FREQUENCY, make_trace

from morti_lab import LEGS, registry
from morti_lab.config import ConfigError, check_range
from morti_lab.costs import evaluate_cost
from morti_lab.cpg.gaits import GaitConfig, register_gait
from morti_lab.results.trace import Trace
from morti_lab.run_spec import validate_run

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_PLUGIN = ROOT / "plugins" / "morti-example-plugin"
SCRATCH_ORIGIN = "morti_scratch_plugin.plugin"
"""The module a scratch third-party distribution registers its plugins from (in process)."""
CANTER = GaitConfig(name="canter", phase_offsets=(0.0, 0.3, 0.7, 0.0))


def register_canter() -> None:
    """The scratch distribution's ``morti_lab.plugins`` entry point: the gait ``canter``."""
    register_gait(CANTER, description="Canter (scratch third party)", origin=SCRATCH_ORIGIN)


@dataclass(frozen=True)
class KneeLoadOptions:
    weight: float = 0.01  # weight of the knee load in the cost

    def __post_init__(self) -> None:
        check_range(self, "weight", 0.0)


def knee_load(options: KneeLoadOptions, window: Trace, *, frequency: float) -> float:
    """Mean over the window of Σ_legs τ_knee² (N² m²)."""
    return float(np.mean(np.sum(window.legs("knee_torque") ** 2, axis=1)))


def load_entry_points(monkeypatch: pytest.MonkeyPatch, *values: str) -> None:
    """Load the plugins again, as a fresh process does, with one ``morti_lab.plugins`` entry
    point per ``"module:attribute"`` value instead of the installed ones. The gait config
    nodes the loading stores go to a copy of Hydra's ``gait`` group."""
    entries = [
        metadata.EntryPoint(f"scratch{i}", value, registry.ENTRY_POINT_GROUP)
        for i, value in enumerate(values)
    ]
    monkeypatch.setattr(
        registry,
        "entry_points",
        lambda group: entries if group == registry.ENTRY_POINT_GROUP else [],
    )
    monkeypatch.setattr(registry, "_loaded", False)
    repo = ConfigStore.instance().repo
    monkeypatch.setitem(repo, "gait", dict(repo.get("gait", {})))
    registry.load_plugins()


def test_an_entry_point_is_called_once_and_its_gait_becomes_a_hydra_choice(
    scratch_registry: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[None] = []

    def counted() -> None:
        calls.append(None)
        register_canter()

    monkeypatch.setattr(sys.modules[__name__], "counted", counted, raising=False)
    load_entry_points(monkeypatch, f"{__name__}:counted")
    registry.load_plugins()
    assert len(calls) == 1
    found = registry.get("gait", "canter")
    assert found.origin == SCRATCH_ORIGIN and not registry.builtin("gait", "canter")
    assert validate_run(compose_run("task=cpg", "gait=canter")).gait == CANTER


def test_a_broken_entry_point_is_reported_and_the_others_still_load(
    scratch_registry: None, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    load_entry_points(monkeypatch, "no_such_plugin_module:register", f"{__name__}:register_canter")
    assert capsys.readouterr().out == (
        "morti-lab: plugin entry point 'scratch0' failed to load: "
        "No module named 'no_such_plugin_module'\n"
    )
    assert "canter" in registry.names("gait")


@pytest.mark.slow
def test_a_third_party_cost_term_is_checked_at_composition_and_weighted_into_the_cost(
    scratch_registry: None,
) -> None:
    registry.register(
        "cost_term", "knee_load", knee_load, schema=KneeLoadOptions, origin=SCRATCH_ORIGIN
    )
    spec = validate_run(compose_run("task=cpg", "+cost.terms.knee_load.weight=0.25"))
    result = evaluate_cost(make_trace(), spec.cost, FREQUENCY, ENTRAINMENT)
    assert result.raw_terms["knee_load"] == pytest.approx(4.0)  # four knees at -1 N m
    assert result.terms["knee_load"] == pytest.approx(0.25 * 4.0)
    assert result.cost == pytest.approx(sum(result.terms.values()))
    with pytest.raises(ConfigError, match=r"^cost\.terms\.knee_load\.weight=-1\.0: must lie in"):
        validate_run(compose_run("task=cpg", "+cost.terms.knee_load.weight=-1"))


@pytest.mark.slow
def test_the_plugin_listing_names_where_each_third_party_plugin_comes_from(
    third_party_reflex: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    registry.register(
        "cost_term", "knee_load", knee_load, schema=KneeLoadOptions, origin=SCRATCH_ORIGIN
    )
    registry.get("task", "plugins").factory(None, None, tmp_path)
    sections = _sections(capsys.readouterr().out)
    assert list(sections) == list(registry.KINDS)
    columns = {kind: [line.split() for line in lines] for kind, lines in sections.items()}
    assert ["knee_load", "morti_scratch_plugin", f"({SCRATCH_ORIGIN})"] in columns["cost_term"]
    assert [third_party_reflex, "toy_reflexes", "(toy_reflexes)"] in columns["reflex"]
    assert ["trot", "morti-lab", "(morti_lab.cpg.gaits)"] in columns["gait"]


@pytest.fixture(scope="module")
def plugin_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding the installed example distribution (package and .dist-info)."""
    target = tmp_path_factory.mktemp("site")
    source = tmp_path_factory.mktemp("source") / EXAMPLE_PLUGIN.name
    shutil.copytree(EXAMPLE_PLUGIN, source)  # setuptools builds in the source folder
    pip_install_into(target, source)
    return target


def morti_lab(cwd: Path, *args: str, plugin: Path | None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    if plugin is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(plugin), env.get("PYTHONPATH", "")])
    return morti_lab_command(cwd, *args, timeout=120, env=env)


@pytest.mark.slow
def test_installed_plugin_is_listed_with_its_distribution(plugin_path: Path, tmp_path: Path):
    assert list(plugin_path.glob("morti_example_plugin-*.dist-info/entry_points.txt"))
    result = morti_lab(tmp_path, "task=plugins", f"hydra.run.dir={tmp_path}", plugin=plugin_path)
    assert result.returncode == 0, result.stderr
    sections = _sections(result.stdout)
    assert any("gallop" in line and "morti-example-plugin" in line for line in sections["gait"])
    assert any(
        "effort" in line and "morti-example-plugin" in line for line in sections["cost_term"]
    )
    assert any(line.split()[0] == "trot" for line in sections["gait"])
    assert any(
        "mismatch" in line and "morti-example-plugin" in line for line in sections["reflex"]
    )


@pytest.mark.slow
def test_third_party_gait_is_a_hydra_choice(plugin_path: Path, tmp_path: Path) -> None:
    result = morti_lab(
        tmp_path, "task=plugins", "gait=gallop", "--cfg", "job", "-p", "gait", plugin=plugin_path
    )
    assert result.returncode == 0, result.stderr
    assert "name: gallop" in result.stdout and "- 0.6" in result.stdout
    without = morti_lab(tmp_path, "task=plugins", "gait=gallop", f"hydra.run.dir={tmp_path / 'w'}",
                        plugin=None)
    if _installed("morti-example-plugin"):  # the environment has it too: gallop is a choice
        assert without.returncode == 0, without.stderr
    else:
        assert without.returncode == 2 and "available: bound, pace, trot, walk" in without.stderr


@pytest.mark.slow
def test_third_party_cost_term_enters_the_cost(plugin_path: Path, tmp_path: Path) -> None:
    result = morti_lab(
        tmp_path,
        "task=rollout",
        "+cost.terms.effort.weight=0.001",
        "task.write_trace=false",
        "rollout.entrainment_s=2",
        "rollout.evaluation_s=2",
        f"hydra.run.dir={tmp_path}",
        plugin=plugin_path,
    )
    assert result.returncode == 0, result.stderr
    rollout = json.loads((tmp_path / "result.json").read_text())
    assert not rollout["failed"], rollout["failure_reason"]
    assert rollout["raw_terms"]["effort"] > 0
    assert rollout["terms"]["effort"] == pytest.approx(0.001 * rollout["raw_terms"]["effort"])


def _installed(distribution: str) -> bool:
    try:
        metadata.distribution(distribution)
    except metadata.PackageNotFoundError:
        return False
    return True


def _sections(listing: str) -> dict[str, list[str]]:
    """``task=plugins`` output split by kind: ``{kind: [indented lines]}``."""
    sections: dict[str, list[str]] = {}
    kind = ""
    for line in listing.splitlines():
        if line and not line.startswith(" ") and line.endswith(":"):
            kind = line[:-1]
            sections[kind] = []
        elif kind and line.strip():
            sections[kind].append(line.strip())
    return sections


@pytest.mark.slow
def test_third_party_reflex_reaches_the_trace_the_result_the_cost_and_the_figure(
    plugin_path: Path, tmp_path: Path
) -> None:
    require("mujoco", "mujoco")
    require("matplotlib", "plots")
    short = ["task=rollout", "+reflexes.mismatch.enabled=true", "rollout.entrainment_s=2",
             "rollout.evaluation_s=2"]
    counted = morti_lab(tmp_path, *short, f"hydra.run.dir={tmp_path / 'on'}", plugin=plugin_path)
    assert counted.returncode == 0, counted.stderr
    ignored = morti_lab(tmp_path, *short, "+cost.terms.feedback.reflex_weights.mismatch=0",
                        f"hydra.run.dir={tmp_path / 'weightless'}", plugin=plugin_path)
    assert ignored.returncode == 0, ignored.stderr
    frame = pd.read_csv(tmp_path / "on" / "trace.csv")
    window = frame[frame["t"] >= 2.0].iloc[:-1]
    columns = [f"reflex_mismatch_{leg}" for leg in LEGS]
    assert set(columns) <= set(frame.columns)
    share = float(window[columns].to_numpy().mean())
    assert share > 0.0  # the reflex acted
    result = json.loads((tmp_path / "on" / "result.json").read_text())
    assert result["reflex_activity"]["mismatch"] == pytest.approx(100 * share, abs=0.1)
    weightless = json.loads((tmp_path / "weightless" / "result.json").read_text())
    # Measuring only, the reflex leaves the motion alone: its weight moves the feedback term by
    # exactly its share of the window.
    assert weightless["distance_m"] == result["distance_m"]
    assert result["raw_terms"]["feedback"] - weightless["raw_terms"]["feedback"] == pytest.approx(
        share, abs=1e-3)
    figure = subprocess.run(
        [sys.executable, "-c",
         "import sys; from pathlib import Path\n"
         "from morti_lab.plots.trace_figures import reflex_activity\n"
         "from morti_lab.results.trace import Trace\n"
         "trace = Trace.from_csv(Path(sys.argv[1]) / 'trace.csv')\n"
         "plotted = reflex_activity(trace, 1.0, Path(sys.argv[1]), 2.0)\n"
         "print(plotted.series['colors']['mismatch'], plotted.series['activity_percent']"
         "['mismatch'].max() > 0)",
         str(tmp_path / "on")],
        capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONPATH": str(plugin_path)},
    )
    assert figure.returncode == 0, figure.stderr
    assert figure.stdout.split() == ["tab:cyan", "True"]
    assert (tmp_path / "on" / "fig4b_reflex_activity.png").is_file()
