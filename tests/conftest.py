"""Shared test helpers: optional dependencies skip locally and fail in CI."""

from __future__ import annotations

import importlib
import importlib.util
import os
import subprocess
import sys
from collections import OrderedDict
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


_COMPOSED: OrderedDict[tuple, object] = OrderedDict()
"""The latest compositions of this process: (overrides, with the hydra node, the working
directory, the ConfigStore's nodes) -> the composed config."""
KEPT_COMPOSITIONS = 64


def _stored_nodes() -> tuple:
    """What Hydra's ConfigStore holds (a test that stores a plugin's node composes anew)."""
    from hydra.core.config_store import ConfigStore

    def walk(node: dict, path: str) -> list:
        found = []
        for name, child in node.items():
            found += walk(child, f"{path}/{name}") if isinstance(child, dict) else [
                (f"{path}/{name}", id(child))]
        return found

    return tuple(sorted(walk(ConfigStore.instance().repo, "")))


def compose_run(*overrides: str, hydra: bool = False):
    """The config a run composes from ``overrides`` (with the ``hydra`` node if ``hydra``), a
    copy of the one composition per process of the same overrides, working directory and
    ConfigStore: Hydra spends about 0.15 s per composition, and the suite composes the same
    overrides hundreds of times. A search path of a test's own folder composes every time (its
    files may change)."""
    import copy

    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    key = (overrides, hydra, os.getcwd(), _stored_nodes())
    if key not in _COMPOSED or any("searchpath" in o for o in overrides):
        GlobalHydra.instance().clear()
        with initialize_config_module(config_module="morti_lab.conf", version_base="1.3"):
            _COMPOSED[key] = compose(config_name="config", overrides=list(overrides),
                                     return_hydra_config=hydra)
        GlobalHydra.instance().clear()
        while len(_COMPOSED) > KEPT_COMPOSITIONS:
            _COMPOSED.popitem(last=False)
    _COMPOSED.move_to_end(key)
    return copy.deepcopy(_COMPOSED[key])


def plain_run(*overrides: str) -> dict:
    """The plain config a run composes from ``overrides`` (without its ``hydra`` node)."""
    from morti_lab.config import to_container

    return {k: v for k, v in to_container(compose_run(*overrides)).items() if k != "hydra"}


def morti_lab_command(cwd: Path | None, *args: str, timeout: float = 300,
                      env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """``morti-lab <args>`` run as a user runs it (``python -m morti_lab.app``) in ``cwd`` (this
    process's by default) with ``env`` (this process's by default), its output captured: a
    process of its own, forked from a prepared one (:mod:`cli_launcher`)."""
    return python_command(["-m", "morti_lab.app", *args], cwd, timeout=timeout, env=env)


def python_command(args: list[str], cwd: Path | None = None, timeout: float | None = 300,
                   env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """``python <args>`` (``-m <module> ...`` or ``<script> ...``) as :func:`morti_lab_command`
    runs the command line."""
    import cli_launcher

    return cli_launcher.run(args, cwd, env=env, timeout=timeout)


def pybullet_steps_side_by_side(python, kernels, command, ticks: int):
    """Step ``python`` (PyBullet's python step) and ``kernels`` (the compiled step around its
    physics, on a twin backend) with ``command`` for ``ticks`` ticks; per tick, after checking
    that the applied controls and the joint, torque and contact readings are equal, yield
    (tick, python's observation, the compiled one)."""
    pytest.importorskip("numba")
    import numpy as np

    from morti_lab.backends.pybullet_kernels import actuate, sense

    glue = kernels.kernel_glue()
    glue.start()
    for tick in range(ticks):
        obs = python.step(command)
        actuate(*glue.actuation[:1], command.hip_current, command.knee_current,
                command.hip_enabled, *glue.actuation[1:])
        kernels.advance()
        assert not sense(*glue.sensing), tick
        glue.finish(False)
        mine = kernels.observation
        assert np.array_equal(kernels.applied_controls(), python.applied_controls())
        for name in ("hip_angle", "knee_velocity", "hip_torque", "knee_torque",
                     "foot_pressure", "contact"):
            assert np.array_equal(getattr(mine, name), getattr(obs, name)), (tick, name)
        yield tick, obs, mine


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


def pytest_configure(config: pytest.Config) -> None:
    """The tests compose as the command does: each config file parsed once per process."""
    from morti_lab.config_files import keep_parsed_files

    keep_parsed_files()


WARMED = (("backend=mujoco", "backend=mujoco,robot=morti_rig"), ("backend=pybullet",))
"""The configurations whose kernels the session compiles (``cli_launcher.py --warm``), a process
per group: MuJoCo's, then the rig's around them (its kernels call MuJoCo's), beside PyBullet's."""


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the numba kernels of both backends and of the rig once (:data:`WARMED`), the two
    backends' in a process each and at once, before pytest-xdist starts its workers: on a cold
    cache (a fresh clone) every worker and every subprocess a test starts would otherwise
    compile them anew, about 8 s of a core each. An xdist worker, a collection or a run without
    numba skips this."""
    if hasattr(session.config, "workerinput") or session.config.option.collectonly:
        return
    if importlib.util.find_spec("numba") is None:
        return
    launcher = Path(__file__).with_name("cli_launcher.py")
    warming = [subprocess.Popen([sys.executable, str(launcher), "--warm", *group],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
               for group in WARMED]
    for process in warming:
        process.wait(timeout=300)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """For the parallel workers (pytest-xdist, ``--dist loadgroup``): the tests that share a
    module- or session-scoped fixture of the suite's own go to one worker (an ``xdist_group``
    named after where the fixture is defined), so each such fixture is built once; a test
    that names its group keeps it. Then the slow tests first, each part in its collected
    order, so the workers end on short tests instead of waiting on one long one."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            shared = _shared_fixture(item)
            if shared is not None:
                item.add_marker(pytest.mark.xdist_group(shared))
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def _shared_fixture(item: pytest.Item) -> str | None:
    """Where the first module- or session-scoped fixture that ``item`` uses is defined (its
    module or conftest folder), if the suite defines it (pytest's own, such as
    ``tmp_path_factory``, are not counted); else None."""
    definitions = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
    for name in getattr(item, "fixturenames", ()):
        for fixture in definitions.get(name, ()):
            if fixture.scope in ("module", "session") and fixture.baseid:
                return fixture.baseid
    return None
