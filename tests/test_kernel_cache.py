"""The numba cache of the kernels is keyed on every kernel module (morti_lab.kernel_cache): an
edit of a module whose kernel another module's kernel calls compiles the caller anew."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import require

from morti_lab import kernel_cache

ROOT = Path(__file__).resolve().parents[1]


def test_the_stamp_covers_every_kernel_module(tmp_path: Path, monkeypatch) -> None:
    files = [tmp_path / "a.py", tmp_path / "b.py"]
    for path in files:
        path.write_text("x = 1\n")
    monkeypatch.setattr(kernel_cache, "PACKAGE", tmp_path)
    monkeypatch.setattr(kernel_cache, "KERNEL_FILES", tuple(files))
    first = kernel_cache.kernel_sources_stamp()
    assert kernel_cache.kernel_sources_stamp() == first
    files[1].write_text("x = 22\n")  # the other module: the stamp of both changes
    assert kernel_cache.kernel_sources_stamp() != first
    assert kernel_cache.is_kernel_file(str(files[0]))
    assert not kernel_cache.is_kernel_file(str(tmp_path / "c.py"))


def test_the_package_lists_every_module_that_compiles_kernels() -> None:
    compiling = {path for path in (ROOT / "morti_lab").rglob("*.py")
                 if any(line.startswith("@njit(cache=True")
                        for line in path.read_text().splitlines())}
    assert compiling == set(kernel_cache.KERNEL_FILES)
    for path in compiling:
        assert "kernel_cache.install()" in path.read_text(), path
    from morti_lab.tasks.doctor import KERNEL_MODULES  # what task=doctor inspects

    named = {ROOT / (module.replace(".", "/") + ".py") for module in KERNEL_MODULES}
    assert named == compiling


def test_the_kernel_locators_come_first_and_install_once() -> None:
    require("numba", "compiled")
    from numba.core import caching

    kernel_cache.install()
    kernel_cache.install()
    ours = [c for c in caching.CacheImpl._locator_classes
            if issubclass(c, kernel_cache._AllKernelSources)]
    assert len(ours) == 3 and caching.CacheImpl._locator_classes[:3] == ours


PROBE_CALLEE = '''

@njit(cache=True)
def _probe():
    return 1.0
'''
PROBE_CALLER = '''

@njit(cache=True)
def _probe_caller():
    return control._probe()
'''
CALL = "from morti_lab.rollout import compiled; print(compiled._probe_caller())"


@pytest.mark.slow
def test_an_edited_callee_module_is_compiled_anew(tmp_path: Path) -> None:
    require("numba", "compiled")
    package = tmp_path / "morti_lab"
    shutil.copytree(ROOT / "morti_lab", package,
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    callee, caller = package / "control" / "kernels.py", package / "rollout" / "compiled.py"
    callee.write_text(callee.read_text() + PROBE_CALLEE)
    caller.write_text(caller.read_text() + PROBE_CALLER)
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)

    def probe() -> str:
        done = subprocess.run([sys.executable, "-c", CALL], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        return done.stdout.strip()

    assert probe() == "1.0"
    assert list((package / "rollout" / "__pycache__").glob("compiled._probe_caller-*.nbi"))
    assert probe() == "1.0"  # from the cache
    callee.write_text(callee.read_text().replace("return 1.0", "return 2.0"))
    assert probe() == "2.0"  # the caller's module is unchanged, its cache is not used
