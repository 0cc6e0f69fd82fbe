"""The plugin registry: duplicate names, unknown names with "did you mean", and the built-in gaits
registered from the package's conf/gait/*.yaml."""

from __future__ import annotations

from importlib.resources import files

import pytest
from hydra import compose, initialize_config_module

from morti_lab import registry
from morti_lab.config import build, load_yaml
from morti_lab.cpg.gaits import GaitConfig
from morti_lab.registry import UnknownPluginError
from morti_lab.spec import validate_run


@pytest.fixture
def scratch_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    """A copy of the registry that the test may change freely."""
    registry.load_plugins()
    monkeypatch.setattr(registry, "_PLUGINS", {k: dict(v) for k, v in registry._PLUGINS.items()})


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


def test_an_unregistered_gait_config_works_directly() -> None:
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose(
            "config",
            overrides=[
                "task=cpg",
                "gait.name=canter",
                "gait.phase_offsets=[0.0,0.1,0.5,0.6]",
            ],
        )
    spec = validate_run(cfg)
    assert spec.gait == GaitConfig(name="canter", phase_offsets=(0.0, 0.1, 0.5, 0.6))
    assert "canter" not in registry.names("gait")
