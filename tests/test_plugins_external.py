"""Plugins from outside: the example distribution in plugins/ is installed with pip into a
temporary folder, and morti-lab finds its gait and cost term through the entry point."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest
from conftest import pip_install_into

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
