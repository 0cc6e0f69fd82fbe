"""Plugins from outside: the example distribution in plugins/ is installed with pip into a
temporary folder, and morti-lab finds its gait, cost term and reflex through the entry point."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pandas as pd
import pytest
from conftest import pip_install_into, require

from morti_lab import LEGS

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_PLUGIN = ROOT / "plugins" / "morti-example-plugin"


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
    return subprocess.run(
        [sys.executable, "-m", "morti_lab.app", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=cwd,
    )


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
         "from morti_lab.plots.rollout import reflex_activity\n"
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
