"""The portable core: cpg, reflexes, control, costs, registry and config import with numpy,
omegaconf and hydra-core only, and ``task=cpg`` runs with the simulators, the optimiser libraries
and matplotlib unimportable (a meta-path blocker on PYTHONPATH). A missing extra is named in one
line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from morti_lab.extras import EXTRAS, MissingExtraError, require

OPTIONAL = ("mujoco", "pybullet", "skopt", "optuna", "cmaes", "matplotlib", "imageio", "ray",
            "sklearn", "scipy")
"""Top-level modules the core must not import."""
BLOCKED = ("mujoco", "pybullet", "skopt", "optuna", "cmaes", "matplotlib", "imageio")

BLOCKER = '''
import importlib.abc
import os
import sys

class _Blocked(importlib.abc.MetaPathFinder):
    names = set(os.environ["BLOCKED_MODULES"].split(","))

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in self.names:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked)", name=name)
        return None

sys.meta_path.insert(0, _Blocked())
'''


def python(code_or_args: list[str], cwd: Path, blocked: tuple[str, ...] = ()
           ) -> subprocess.CompletedProcess[str]:
    """``python <args>`` in a subprocess, with ``blocked`` top-level modules unimportable."""
    env = dict(os.environ)
    if blocked:
        site = cwd / "blocker"
        site.mkdir(exist_ok=True)
        (site / "sitecustomize.py").write_text(BLOCKER)
        env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")])
        env["BLOCKED_MODULES"] = ",".join(blocked)
    return subprocess.run([sys.executable, *code_or_args], capture_output=True, text=True,
                          timeout=120, env=env, cwd=cwd)


@pytest.mark.slow
def test_the_core_imports_no_simulator_optimiser_or_plotting_module(tmp_path: Path) -> None:
    code = (
        "import sys, json\n"
        "import morti_lab, morti_lab.registry as registry\n"
        "registry.load_plugins()\n"
        "names = {kind: registry.names(kind) for kind in registry.KINDS}\n"
        "import morti_lab.cpg, morti_lab.reflexes, morti_lab.control, morti_lab.costs\n"
        "import morti_lab.config, morti_lab.cpg.gaits, morti_lab.backends.base\n"
        "print(json.dumps({'modules': sorted(sys.modules), 'names': names}))\n"
    )
    result = python(["-c", code], tmp_path)
    assert result.returncode == 0, result.stderr
    loaded = json.loads(result.stdout)
    tops = {name.split(".")[0] for name in loaded["modules"]}
    assert not tops & {*OPTIONAL, "pandas"}
    assert not [m for m in loaded["modules"] if m.startswith(("morti_lab.backends.mujoco",
                "morti_lab.backends.pybullet", "morti_lab.optimizers", "morti_lab.tasks"))]
    assert {"mujoco", "pybullet"} <= set(loaded["names"]["backend"])
    assert {"skopt_gp", "tpe"} <= set(loaded["names"]["optimizer"])


def test_the_blocker_makes_the_optional_modules_unimportable(tmp_path: Path) -> None:
    result = python(["-c", "import mujoco"], tmp_path, blocked=BLOCKED)
    assert result.returncode != 0 and "blocked" in result.stderr


@pytest.mark.slow
def test_a_cpg_only_task_runs_without_simulators_optimisers_or_plots(tmp_path: Path) -> None:
    result = python(["-m", "morti_lab.app", "task=cpg", "task.duration=2",
                     f"hydra.run.dir={tmp_path / 'run'}"], tmp_path, blocked=BLOCKED)
    assert result.returncode == 0, result.stderr
    assert "largest phase-lock error" in result.stdout
    lines = (tmp_path / "run" / "cpg_trace.csv").read_text().splitlines()
    assert lines[0].startswith("t,phase_FL") and len(lines) == 1 + 1000  # 2 s at 500 Hz


@pytest.mark.slow
def test_a_rollout_without_its_simulator_names_the_extra(tmp_path: Path) -> None:
    result = python(["-m", "morti_lab.app", "task=rollout", "rollout.entrainment_s=0.1",
                     "rollout.evaluation_s=0.1", f"hydra.run.dir={tmp_path / 'run'}"],
                    tmp_path, blocked=BLOCKED)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1] == (
        'morti-lab: error: backend=mujoco needs the extra [mujoco]: pip install "morti-lab[mujoco]"'
    )


def test_require_names_the_extra_and_keeps_a_broken_install_error(tmp_path: Path,
                                                                  monkeypatch) -> None:
    with pytest.raises(MissingExtraError) as caught:
        monkeypatch.setitem(EXTRAS, "no_such_simulator", "no_such_extra")
        require("no_such_simulator", "backend=no_such")
    assert str(caught.value) == ('backend=no_such needs the extra [no_such_extra]: '
                                 'pip install "morti-lab[no_such_extra]"')
    (tmp_path / "broken_sim.py").write_text("import no_such_dependency_inside\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(EXTRAS, "broken_sim", "broken")
    with pytest.raises(ModuleNotFoundError, match="no_such_dependency_inside"):
        require("broken_sim", "backend=broken")


def test_every_extra_named_for_a_module_is_an_extra_of_the_distribution() -> None:
    import tomllib

    pyproject = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    extras = pyproject["project"]["optional-dependencies"]
    assert set(EXTRAS.values()) <= set(extras)
    (everything,) = extras["all"]
    assert set(everything.removeprefix("morti-lab[").removesuffix("]").split(",")) == {
        "mujoco", "pybullet", "optim", "plots", "compiled", "ray", "launchers", "test", "dashboard"}
    core = {req.split(">")[0].split("<")[0].split("=")[0] for req in
            pyproject["project"]["dependencies"]}
    assert core == {"hydra-core", "omegaconf", "numpy", "pandas", "packaging"}
