"""A plain (non-editable) ``pip install .`` ships the Hydra configs: the installed package
composes the default run from its own copy of ``conf/``, away from the source tree."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import pip_install_into, require

ROOT = Path(__file__).resolve().parents[1]

CHECK = """
import pathlib, morti_lab, morti_lab.conf
from hydra import compose, initialize_config_module
from morti_lab.run_spec import validate_run
with initialize_config_module("morti_lab.conf", version_base="1.3"):
    spec = validate_run(compose("config", overrides=["gait=bound"]))
print(pathlib.Path(morti_lab.conf.__file__).parent)
print(spec.task.name, spec.gait.name, spec.backend.name)
"""


@pytest.mark.slow
def test_a_plain_install_finds_its_configs(tmp_path: Path) -> None:
    source, target = tmp_path / "source", tmp_path / "site"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    for name in ("conf", "morti_lab"):
        shutil.copytree(ROOT / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
    pip_install_into(target, source)
    assert (target / "morti_lab" / "conf" / "gait" / "trot.yaml").is_file()
    env = {**os.environ, "PYTHONPATH": str(target)}
    result = subprocess.run(
        [sys.executable, "-c", CHECK],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    conf_dir, chosen = result.stdout.strip().splitlines()[-2:]
    assert Path(conf_dir).is_relative_to(target)
    assert chosen == "campaign bound mujoco"


def test_a_missing_extra_skips_locally_and_fails_in_ci(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="no_such_module_xyz is not importable"):
        require("no_such_module_xyz", "all")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true: required extras"):
        require("no_such_module_xyz", "all")
    with pytest.raises(pytest.skip.Exception):  # not required in CI: still a skip
        require("no_such_module_xyz", required_in_ci=False)
