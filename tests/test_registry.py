"""The plugin registry: duplicate names, unknown names with "did you mean", and the built-in gaits
registered from the package's conf/gait/*.yaml, and the lazy registration of the built-ins."""

from __future__ import annotations

import importlib
import sys
from importlib.resources import files

import pytest
from hydra import compose, initialize_config_module

from morti_lab import registry
from morti_lab.config import ConfigError, build, load_yaml
from morti_lab.cpg.gaits import GaitConfig
from morti_lab.registry import UnknownPluginError
from morti_lab.run_spec import validate_run


def make_one() -> str:
    """A factory."""
    return "one"


def make_other() -> str:
    """Another factory."""
    return "other"


def test_registering_the_same_object_twice_is_a_no_op(scratch_registry: None) -> None:
    registry.register("task", "scratch", make_one)
    registry.register("task", "scratch", make_one)
    assert registry.get("task", "scratch").factory is make_one
    assert registry.get("task", "scratch").description == "A factory."


def test_a_different_object_under_a_taken_name_raises(scratch_registry: None) -> None:
    registry.register("task", "scratch", make_one)
    with pytest.raises(ValueError, match="task 'scratch' is already registered by"):
        registry.register("task", "scratch", make_other)
    assert registry.get("task", "scratch").factory is make_one


def test_decorator_form_registers(scratch_registry: None) -> None:
    @registry.register("reflex", "scratch_reflex")
    def factory(options: object) -> object:
        return options

    assert "scratch_reflex" in registry.names("reflex")


def test_unknown_name_lists_the_known_ones_with_did_you_mean() -> None:
    with pytest.raises(UnknownPluginError) as caught:
        registry.get("gait", "trott")
    message = str(caught.value)
    assert "did you mean 'trot'?" in message
    known = registry.names("gait")  # the built-ins and any installed plugin's gaits, sorted
    assert {"bound", "pace", "trot", "walk"} <= set(known) and known == sorted(known)
    assert f"available: {', '.join(known)}" in message
    with pytest.raises(
        UnknownPluginError, match=f"available: {', '.join(registry.names('reflex'))}"
    ):
        registry.get("reflex", "zzz")


def test_unknown_kind_raises() -> None:
    with pytest.raises(ValueError, match="unknown plugin kind 'gaits'"):
        registry.register("gaits", "x", make_one)


def test_every_gait_yaml_is_a_registered_gait() -> None:
    folder = files("morti_lab.conf").joinpath("gait")
    yamls = sorted(p for p in folder.iterdir() if p.name.endswith(".yaml"))
    assert yamls
    for path in yamls:
        gait = build(GaitConfig, load_yaml(path), path.name)
        plugin = registry.get("gait", gait.name)
        assert plugin.factory() == gait
        assert plugin.schema is GaitConfig
        assert plugin.description  # the YAML's first comment line, for task=plugins


def test_every_reflex_and_gait_appears_in_the_plugin_table() -> None:
    from morti_lab.tasks.plugins import plugin_table

    rows = {(kind, name) for kind, name, _, _ in plugin_table()}
    for kind in ("gait", "reflex"):
        for name in registry.names(kind):
            assert (kind, name) in rows


def test_a_run_uses_a_registered_gait_whose_offsets_it_may_override() -> None:
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        tuned = compose("config", overrides=["task=cpg", "gait=trot",
                                             "gait.phase_offsets=[0.0,0.45,0.5,0.0]"])
        unregistered = compose("config", overrides=["task=cpg", "gait.name=canter"])
    assert validate_run(tuned).gait == GaitConfig(name="trot", phase_offsets=(0.0, 0.45, 0.5, 0.0))
    known = ", ".join(registry.names("gait"))
    with pytest.raises(ConfigError, match=f"gait.name=canter: unknown gait; available: {known}"):
        validate_run(unregistered)


def test_every_builtin_resolves_to_the_attribute_it_names() -> None:
    for kind, table in registry.BUILTINS.items():
        for name, target in table.items():
            module, _, attribute = target.partition(":")
            found = registry.get(kind, name)
            assert found.factory is getattr(importlib.import_module(module), attribute), target
            assert found.origin == module


def test_a_lazy_registration_imports_its_module_on_first_look_up(
    scratch_registry: None, tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "lazy_scratch_plugin.py").write_text(
        "from morti_lab import registry\n"
        "def make(options):\n    '''A lazily registered task.'''\n    return 'made'\n"
        "registry.register('task', 'lazy_scratch', make)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    registry.register("task", "lazy_scratch", "lazy_scratch_plugin:make")
    assert "lazy_scratch" in registry.names("task")
    assert "lazy_scratch_plugin" not in sys.modules
    found = registry.get("task", "lazy_scratch")
    assert found.factory(None) == "made" and found.description == "A lazily registered task."
    assert "lazy_scratch_plugin" in sys.modules


def test_a_lazy_builtin_name_is_taken_before_its_module_is_imported(
    scratch_registry: None,
) -> None:
    registry._LAZY["backend"]["scratch_sim"] = "morti_lab.backends.scratch_sim:make"
    with pytest.raises(ValueError, match="backend 'scratch_sim' is already registered by "
                                         "morti_lab.backends.scratch_sim"):
        registry.register("backend", "scratch_sim", make_one)
    with pytest.raises(ValueError, match="must be 'module:attribute'"):
        registry.register("backend", "other_sim", "no_colon")


def test_a_module_that_does_not_register_its_name_is_reported(
    scratch_registry: None
) -> None:
    registry.register("task", "unregistered", "morti_lab.cpg.network:PhaseNetwork")
    with pytest.raises(ImportError, match="morti_lab.cpg.network did not register task "
                                          "'unregistered'"):
        registry.get("task", "unregistered")
