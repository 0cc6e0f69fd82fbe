"""``task=doctor``: every extra of the installed metadata is reported, a missing package or
plugin comes with its install command, the numba cache check follows numba's own cache, the
OpenGL probe survives a crash or a hang, and the task composes."""

from __future__ import annotations

import importlib
import importlib.metadata
import json
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import compose_run, require

import morti_lab.app  # noqa: F401  (registers every built-in plugin)
from morti_lab.app import run_task
from morti_lab.config import ConfigError, to_container
from morti_lab.executors.process import available_cpus
from morti_lab.run_spec import validate_run
from morti_lab.tasks import doctor

REAL_VERSION = importlib.metadata.version


def composed(*overrides: str):
    return compose_run("task=doctor", *overrides)


@pytest.fixture
def without(monkeypatch: pytest.MonkeyPatch) -> Iterator[set[str]]:
    """Distributions named in the yielded set look uninstalled to importlib.metadata."""
    hidden: set[str] = set()

    def version(name: str) -> str:
        if name in hidden:
            raise importlib.metadata.PackageNotFoundError(name)
        return REAL_VERSION(name)

    monkeypatch.setattr(importlib.metadata, "version", version)
    yield hidden


def test_the_report_lists_every_extra_of_the_installed_metadata() -> None:
    found = importlib.metadata.metadata("morti-lab")
    rows = {row["extra"]: row for row in doctor.extras_report()}
    assert list(rows) == found.get_all("Provides-Extra")
    for line in found.get_all("Requires-Dist"):
        name, _, marker = line.partition(";")
        if "extra ==" not in marker:
            continue
        extra = marker.split("extra ==")[1].strip().strip("\"'")
        named = [r["name"] for r in rows[extra]["requirements"]] + rows[extra]["includes"]
        assert any(n in name for n in named), (extra, line)


def test_a_missing_package_or_plugin_is_reported_with_its_install_command(
        without: set[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    without |= {"mujoco", "morti-hardware"}
    run_task(composed(), tmp_path)  # a report: missing pieces do not raise
    report = json.loads((tmp_path / doctor.DOCTOR_FILE).read_text())
    extras = {row["extra"]: row for row in report["extras"]}
    assert extras["mujoco"]["installed"] is False
    assert extras["mujoco"]["requirements"][0]["status"] == "missing"
    assert extras["all"]["installed"] is False  # through the extra it includes
    missing = {row["piece"]: row["install"] for row in report["missing"]}
    assert missing["extra [mujoco]"] == 'pip install "morti-lab[mujoco]"'
    assert missing["plugin morti-hardware"] == "pip install ./plugins/morti-hardware"
    assert missing["headless OpenGL (videos)"] == 'pip install "morti-lab[mujoco]"'
    assert "extra [all]" not in missing  # installing [mujoco] completes it
    assert report["versions"]["mujoco"] is None
    printed = capsys.readouterr().out
    assert 'pip install "morti-lab[mujoco]"' in printed
    assert "pip install ./plugins/morti-hardware" in printed


def test_a_package_of_the_wrong_version_counts_as_missing(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(importlib.metadata, "version",
                        lambda name: "0.1" if name == "numba" else REAL_VERSION(name))
    compiled = {row["extra"]: row for row in doctor.extras_report()}["compiled"]
    assert compiled["requirements"][0]["status"].startswith("needs >=")
    assert compiled["install"] == 'pip install "morti-lab[compiled]"'


KERNELS = ("from numba import njit\n\n\n@njit(cache=True)\ndef add(a, b):\n"
           "    return a + b\n\n\ndef plain(a):\n    return a\n")


def test_the_numba_cache_is_cold_then_warm_then_stale_after_an_edit(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    require("numba", "compiled")
    shared, other = "doctor_scratch_kernels", "doctor_scratch_other_kernels"
    for name in (shared, other):
        (tmp_path / f"{name}.py").write_text(KERNELS)
    monkeypatch.syspath_prepend(str(tmp_path))
    modules = {shared: None, other: "pybullet"}  # the second serves another backend only

    def fresh_import(name: str):  # as a new process sees it
        sys.modules.pop(name, None)
        importlib.invalidate_caches()
        return importlib.import_module(name)

    try:
        module = fresh_import(shared)
        fresh_import(other)
        assert doctor.module_kernels(module) == {"add": "cold"}
        cold = doctor.numba_cache_report("mujoco", modules)
        assert cold["state"] == "cold" and cold["install"] == doctor.WARM_COMMAND
        assert module.add(1, 2) == 3  # compiles and writes the cache
        assert doctor.module_kernels(module) == {"add": "warm"}
        assert doctor.module_kernels(fresh_import(shared)) == {"add": "warm"}
        warm = doctor.numba_cache_report("mujoco", modules)
        assert warm["state"] == "warm" and warm["install"] is None
        elsewhere = doctor.numba_cache_report("pybullet", modules)
        assert elsewhere["install"] == f"{doctor.WARM_COMMAND} backend=pybullet"
        source = tmp_path / f"{shared}.py"
        source.write_text(source.read_text() + "\n# edited\n")
        assert doctor.module_kernels(fresh_import(shared)) == {"add": "stale"}
        assert doctor.numba_cache_report("mujoco", modules)["state"] == "stale"
    finally:
        sys.modules.pop(shared, None)
        sys.modules.pop(other, None)


@pytest.mark.parametrize(("code", "detail"), [
    ("import os; os.abort()", "crashed (signal"),
    ("import time; time.sleep(30)", "did not finish in 0.5 s"),
])
@pytest.mark.slow
def test_the_opengl_probe_survives_a_crash_or_a_hang(
        monkeypatch: pytest.MonkeyPatch, code: str, detail: str) -> None:
    monkeypatch.setattr(importlib.metadata, "version",
                        lambda name: "3.1" if name == "mujoco" else REAL_VERSION(name))
    found = doctor.probe_opengl(0.5, code)
    assert found["ok"] is False and detail in found["detail"]
    assert found["install"] == "apt-get install libosmesa6 libegl1 libgl1 libgl1-mesa-dri"


@pytest.mark.slow
def test_task_doctor_composes_and_validates_its_options() -> None:
    spec = validate_run(composed())
    assert spec.task.name == "doctor"
    assert spec.task.options == doctor.DoctorOptions(warm=False, gl_timeout_s=60.0)
    assert validate_run(composed("task.warm=true")).task.options.warm is True
    with pytest.raises(ConfigError, match="task.gl_timeout_s"):
        validate_run(composed("task.gl_timeout_s=0"))


@pytest.mark.parametrize(("overrides", "workers"), [
    ((), available_cpus()),
    (("executor.workers=3",), 3),
    (("executor=serial",), 1),
])
def test_the_cpus_are_those_the_executor_will_use(overrides: tuple[str, ...],
                                                  workers: int) -> None:
    cfg = composed(*overrides)
    cpus = doctor.cpu_report(validate_run(cfg), to_container(cfg))
    assert cpus["workers"] == workers
    assert cpus["available_cpus"] == available_cpus()
