"""The parsed-config-file cache (morti_lab.config_files) composes what Hydra composes without
it, and a file changed on disk is read again."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir, initialize_config_module
from hydra._internal.sources_registry import SourcesRegistry
from hydra.core.plugins import Plugins
from omegaconf import OmegaConf

from morti_lab import config_files


def pkg_source() -> type:
    """The class Hydra reads ``pkg://`` config files with (its plugin scan imports it anew)."""
    Plugins.instance()
    return SourcesRegistry.instance().resolve("pkg")

OVERRIDES = [
    [],
    ["task=rollout", "gait=bound", "reflexes=no_eto"],
    ["optimizer=tpe", "executor=serial", "params.hip_amplitude=12"],
    ["experiment=reflex_ablation"],
    ["task=calibrate", "backend=pybullet"],
]


def composed(overrides: list[str]) -> str:
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        return OmegaConf.to_yaml(compose("config", overrides=overrides, return_hydra_config=True))


@pytest.mark.parametrize("overrides", OVERRIDES)
@pytest.mark.slow
def test_a_composition_with_parsed_files_kept_is_the_one_without(overrides, monkeypatch):
    config_files.keep_parsed_files()
    cached = pkg_source()._read_config
    assert getattr(cached, "keeps_parsed_files", False)
    first, again = composed(overrides), composed(overrides)  # the second from the kept files
    assert any(key[0] == "morti_lab.conf" and key[2].endswith("config.yaml")
               for key in config_files._PARSED)  # Hydra read through the cache
    monkeypatch.setattr(pkg_source(), "_read_config", cached.__wrapped__)
    assert not getattr(pkg_source()._read_config, "keeps_parsed_files", False)
    plain = composed(overrides)
    assert first == plain and again == plain


def test_keeping_parsed_files_twice_wraps_hydra_once():
    config_files.keep_parsed_files()
    wrapped = pkg_source()._read_config
    config_files.keep_parsed_files()
    assert pkg_source()._read_config is wrapped


def scratch_config_package(tmp_path: Path, name: str, monkeypatch) -> Path:
    """A config package ``name`` on the path, its ``config.yaml`` holding ``value: 1``."""
    package = tmp_path / name
    package.mkdir()
    (package / "__init__.py").write_text("")
    config = package / "config.yaml"
    config.write_text("value: 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    return config


@pytest.mark.slow
def test_a_file_changed_on_disk_is_read_again(tmp_path: Path, monkeypatch):
    config = scratch_config_package(tmp_path, "scratch_conf", monkeypatch)
    config_files.keep_parsed_files()

    def value() -> int:
        with initialize_config_module("scratch_conf", version_base="1.3"):
            return compose("config").value

    def parsed() -> int:
        return sum(key[2] == str(config) for key in config_files._PARSED)

    assert value() == 1 and parsed() == 1
    assert value() == 1 and parsed() == 1  # the second composition parsed nothing
    config.write_text("value: 22\n")  # another size
    assert value() == 22
    stat = config.stat()
    config.write_text("value: 33\n")  # same size: the modification time tells
    os.utime(config, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    assert value() == 33
    assert parsed() == 3
    sys.modules.pop("scratch_conf", None)


def test_a_file_config_source_is_left_to_hydra(tmp_path: Path):
    (tmp_path / "config.yaml").write_text("value: 5\n")
    config_files.keep_parsed_files()
    with initialize_config_dir(str(tmp_path), version_base="1.3"):
        assert compose("config").value == 5


def hydras_sequence(overrides: list[str], monkeypatch) -> tuple[list[str], int]:
    """What Hydra composes for ``morti-lab <overrides>``: the config for its mode, the run's
    (with the ``hydra.mode=RUN`` Hydra adds), and, as a multirun job is composed twice, the
    run's again; as YAML, with the count of compositions made."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode

    compose_config = ConfigLoaderImpl._load_configuration_impl
    made = []

    def counted(*args, **kwargs):
        made.append(1)
        return compose_config(*args, **kwargs)

    monkeypatch.setattr(ConfigLoaderImpl, "_load_configuration_impl", counted)
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        hydra = GlobalHydra.instance().hydra
        mode = hydra.compose_config("config", list(overrides), run_mode=RunMode.MULTIRUN,
                                    with_log_configuration=False, validate_sweep_overrides=False)
        runs = [hydra.compose_config("config", [*overrides, "hydra.mode=RUN"],
                                     run_mode=RunMode.RUN, with_log_configuration=False)
                for _ in range(2)]
    runs[0].hydra.job.name = "changed by its run"  # a copy: the next one is not changed
    return [OmegaConf.to_yaml(c) for c in (mode, *runs)], len(made)


@pytest.mark.parametrize("overrides", OVERRIDES)
@pytest.mark.slow
def test_a_kept_composition_is_hydras_own_made_once(overrides, monkeypatch):
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    config_files.keep_parsed_files()
    config_files.keep_compositions()
    kept = ConfigLoaderImpl.load_configuration
    assert getattr(kept, "keeps_compositions", False)
    mine, made = hydras_sequence(overrides, monkeypatch)
    monkeypatch.setattr(ConfigLoaderImpl, "load_configuration", kept.__wrapped__)
    hydras, hydra_made = hydras_sequence(overrides, monkeypatch)
    assert made == 1 and hydra_made == 3
    assert "changed by its run" in mine[1] and "changed by its run" in hydras[1]
    assert mine == hydras
    assert "mode: RUN" in mine[2] and "- hydra.mode=RUN" in mine[2]


def test_a_sweep_or_a_file_source_is_composed_by_hydra(tmp_path: Path, monkeypatch):
    (tmp_path / "extra.yaml").write_text("value: 5\n")
    config_files.keep_parsed_files()
    config_files.keep_compositions()
    _, made = hydras_sequence([f"hydra.searchpath=[file://{tmp_path}]"], monkeypatch)
    assert made == 3  # a file:// source's state is not known: composed each time
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode

    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        hydra = GlobalHydra.instance().hydra
        swept = hydra.compose_config("config", ["reflexes=all,none"], run_mode=RunMode.MULTIRUN,
                                     with_log_configuration=False)
        assert swept.hydra.overrides.task == ["reflexes=all,none"]
        loader = hydra.config_loader
        assert not getattr(loader, "_kept_compositions", {})


@pytest.mark.slow
def test_a_kept_composition_is_made_anew_once_a_file_it_read_changed(tmp_path: Path, monkeypatch):
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode

    config = scratch_config_package(tmp_path, "scratch_kept_conf", monkeypatch)
    config_files.keep_parsed_files()
    config_files.keep_compositions()
    with initialize_config_module("scratch_kept_conf", version_base="1.3"):
        hydra = GlobalHydra.instance().hydra

        def value() -> int:
            return hydra.compose_config("config", [], run_mode=RunMode.RUN,
                                        with_log_configuration=False).value

        assert value() == 1
        assert len(hydra.config_loader._kept_compositions) == 1
        config.write_text("value: 22\n")
        assert value() == 22
    sys.modules.pop("scratch_kept_conf", None)
