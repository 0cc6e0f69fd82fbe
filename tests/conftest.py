"""Shared test helpers: optional dependencies skip locally and fail in CI."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest


def in_ci() -> bool:
    """Whether the suite runs in CI (``CI=true``, as CI services and ``.ci/run`` set it)."""
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def missing(reason: str, required_in_ci: bool = True) -> None:
    """Skip the calling test (or module), or fail it in CI, where every required extra is
    installed and headless OpenGL is set up."""
    if in_ci() and required_in_ci:
        pytest.fail(f"{reason} (CI=true: required extras must be installed)", pytrace=False)
    pytest.skip(reason, allow_module_level=True)


def require(module: str, extra: str | None = None, required_in_ci: bool = True) -> ModuleType:
    """``import module``; a test without it skips locally and fails in CI. The error is kept
    in the message, so a broken install (an ImportError inside the module) shows."""
    try:
        return importlib.import_module(module)
    except ImportError as error:
        hint = f" (pip install 'morti-lab[{extra}]')" if extra else ""
        missing(f"{module} is not importable{hint}: {error}", required_in_ci)
        raise  # unreachable: missing() raises


def pip_install_into(target: Path, source: Path) -> None:
    """``pip install --no-deps --target target source``: a distribution installed into a plain
    folder, as a user's ``pip install`` would lay it out (tests put it on ``PYTHONPATH``)."""
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(target),
         str(source)],
        check=True, capture_output=True, text=True, timeout=240,
        env={**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1"},
    )


@pytest.fixture
def scratch_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    """A copy of the plugin registry that the test may change freely. The lazily registered
    plugins are imported first: a module first imported during the test would register into
    the copy only, and a later ``registry.get`` would find it imported but not registered."""
    from morti_lab import registry

    registry.load_plugins()
    for kind, lazy in registry._LAZY.items():
        for name in list(lazy):
            try:
                registry.get(kind, name)
            except ImportError:  # an optional dependency that is not installed
                pass
    monkeypatch.setattr(registry, "_PLUGINS", {k: dict(v) for k, v in registry._PLUGINS.items()})
    monkeypatch.setattr(registry, "_LAZY", {k: dict(v) for k, v in registry._LAZY.items()})


@pytest.fixture
def third_party_reflex(scratch_registry: None) -> str:
    """The name of a reflex registered, in a scratch registry, the way a third party's
    distribution registers one (:mod:`toy_reflexes`), whether or not a real plugin is
    installed."""
    import toy_reflexes

    toy_reflexes.register()
    return toy_reflexes.FootDown.name
