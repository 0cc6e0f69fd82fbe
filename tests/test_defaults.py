"""Every default is written once, in conf/: a schema takes its defaults from its config file
(``@defaults_from``) or has none, and every option of every config group gives every field of
the schemas it configures, so that reading conf/ shows every value a run uses. None is no value:
an optional field may be None in its class (not set) where no file gives it."""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Any

import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

import morti_lab.app  # noqa: F401  (registers every built-in plugin)
from morti_lab import registry
from morti_lab.config import Section, defaults_from, read_yaml, to_container
from morti_lab.control.motor import MotorConstants
from morti_lab.run_spec import CostSpec, RunSpec

RECORDS = (RunSpec, CostSpec, Section, registry.Plugin)
"""Dataclasses of the validated run that are no config schema."""
PLUGIN_SECTIONS = {"reflexes": "reflex", "perturbations": "perturbation"}
"""Sections of the run that map names to a plugin kind's options."""
PRESET_GROUPS = ("hydra", "experiment")
"""Config folders that hold presets of other groups' keys, not options of one section."""


def nested(hint: Any) -> list[type]:
    """The dataclasses a field of type ``hint`` holds (itself, or inside Optional, list, dict)."""
    if dataclasses.is_dataclass(hint):
        return [hint]
    return [found for arg in typing.get_args(hint) for found in nested(arg)]


def built_in_schemas() -> list[type]:
    """Every schema of morti-lab's own sections and plugins, with the dataclasses nested in them."""
    plugins = [p.schema for p in registry.all_plugins()
               if p.schema is not None and p.origin.startswith("morti_lab")]
    found: list[type] = []
    pending = [RunSpec, MotorConstants, *plugins]
    while pending:
        schema = pending.pop()
        if schema in found:
            continue
        found.append(schema)
        pending += [n for hint in typing.get_type_hints(schema).values() for n in nested(hint)]
    return sorted((s for s in found if s not in RECORDS), key=lambda schema: schema.__name__)


def has_value(field: dataclasses.Field) -> bool:
    """Whether ``field`` has a default other than None (not set)."""
    return (field.default not in (dataclasses.MISSING, None)
            or field.default_factory is not dataclasses.MISSING)


def source_keys(schema: type) -> set[str]:
    """The keys of the config section a schema reads its defaults from (none: no file)."""
    if "defaults_file" not in schema.__dict__:
        return set()
    path, _, key = schema.defaults_file.partition(":")
    values = read_yaml((files("morti_lab.conf") / path).read_text())  # keys: no interpolation
    for part in key.split(".") if key else ():
        values = values[part]
    return set(values)


def may_be_left_out(schema: type, field: dataclasses.Field) -> bool:
    """An optional field that is None (not set) unless a run sets it."""
    return field.default is None and field.name not in source_keys(schema)


@pytest.mark.parametrize("schema", built_in_schemas(), ids=lambda schema: schema.__name__)
def test_a_schema_takes_its_defaults_from_conf_or_has_none(schema: type) -> None:
    if "defaults_file" in schema.__dict__:
        path = schema.defaults_file.split(":")[0]
        assert (files("morti_lab.conf") / path).is_file(), schema.defaults_file
        return
    defaulted = [f.name for f in dataclasses.fields(schema) if f.init and has_value(f)]
    assert not defaulted, (
        f"{schema.__name__}.{defaulted[0]}: a default in the class; give it in conf/ and "
        f"decorate the class with @defaults_from")


def group_options() -> list[tuple[str, str]]:
    root = files("morti_lab.conf")
    return sorted((group.name, option.name.removesuffix(".yaml"))
                  for group in root.iterdir() if group.is_dir() and group.name not in PRESET_GROUPS
                  for option in group.iterdir() if option.name.endswith(".yaml"))


def not_given(schema: type, values: Any, key: str) -> list[str]:
    """Dotted keys of ``schema``'s fields that ``values`` (a composed section) leaves out."""
    if not isinstance(values, dict):
        return []
    hints = typing.get_type_hints(schema)
    missing = []
    for field in dataclasses.fields(schema):
        if not field.init:
            continue
        if field.name not in values:
            if not may_be_left_out(schema, field):
                missing.append(f"{key}.{field.name}")
            continue
        value = values[field.name]
        for inner in nested(hints[field.name]):
            if typing.get_origin(hints[field.name]) is dict and isinstance(value, dict):
                for name, item in value.items():
                    missing += not_given(inner, item, f"{key}.{field.name}.{name}")
            else:
                missing += not_given(inner, value, f"{key}.{field.name}")
    return missing


def plugin_section(kind: str, name: str, values: dict[str, Any], key: str) -> list[str]:
    options = {k: v for k, v in values.items() if k not in ("name", "enabled")}
    schema = registry.get(kind, name).schema
    return [] if schema is None else not_given(schema, options, key)


def not_given_by_run(run: dict[str, Any]) -> list[str]:
    """Every schema field of every section of a composed run (the sections of a
    :class:`RunSpec`) that the run does not give."""
    missing: list[str] = []
    for section, hint in typing.get_type_hints(RunSpec).items():
        values = run.get(section) or {}
        if hint is Section:  # task, robot, backend, optimizer, executor: kind = section
            missing += plugin_section(section, values["name"], values, section)
        elif section in PLUGIN_SECTIONS:
            for name, options in values.items():
                missing += plugin_section(PLUGIN_SECTIONS[section], name, options,
                                          f"{section}.{name}")
        elif hint is CostSpec:
            missing += [] if "failure_penalty" in values else ["cost.failure_penalty"]
            missing += not_given(typing.get_type_hints(CostSpec)["failure"], values["failure"],
                                 "cost.failure")
            for name, options in values["terms"].items():
                missing += plugin_section("cost_term", name, options, f"cost.terms.{name}")
        elif dataclasses.is_dataclass(hint):
            missing += not_given(hint, values, section)
    return missing


@pytest.fixture(scope="module")
def hydra_conf() -> Iterator[None]:
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        yield


@pytest.mark.parametrize(("group", "option"), group_options())
@pytest.mark.slow
def test_every_option_of_every_group_gives_every_field(
    group: str, option: str, hydra_conf: None
) -> None:
    override = f"{group}=[{option}]" if group == "perturbations" else f"{group}={option}"
    run = to_container(compose("config", overrides=[override]))
    run.pop("hydra", None)
    assert not_given_by_run(run) == [], f"conf/{group}/{option}.yaml composed leaves these out"


def test_a_default_written_in_the_class_too_is_refused() -> None:
    with pytest.raises(TypeError, match=r"Twice\.timestep: default written in the class"):
        @defaults_from("backend/mujoco.yaml")
        class Twice:
            timestep: float = 0.002


def test_an_optional_field_the_file_leaves_out_may_be_unset() -> None:
    @dataclass(frozen=True)
    @defaults_from("task/cpg.yaml")
    class Unset:
        duration: float
        initial_phases: tuple[float, ...] | None
        speed: float | None = None

    assert (Unset().duration, Unset().initial_phases, Unset().speed) == (10.0, None, None)
    with pytest.raises(TypeError, match=r"NotOptional\.speed: default written in the class"):
        @defaults_from("task/cpg.yaml")
        class NotOptional:
            duration: float
            initial_phases: tuple[float, ...] | None
            speed: float = None  # type: ignore[assignment]


def test_a_field_the_file_lacks_and_a_key_that_is_no_field_are_refused() -> None:
    with pytest.raises(TypeError, match=r"backend/mujoco\.yaml: gravity missing"):
        @defaults_from("backend/mujoco.yaml")
        class Extra:
            gravity: float

    with pytest.raises(TypeError, match=r"control/default\.yaml:hip_pid: ki is not a field"):
        @defaults_from("control/default.yaml", "hip_pid")
        class Fewer:
            kp: float


def test_the_defaults_are_the_config_files_values(hydra_conf: None) -> None:
    @dataclass(frozen=True)
    @defaults_from("control/default.yaml", "hip_pid")
    class HipGains:
        kp: float
        ki: float
        kd: float
        integral_limit: float

    gains = to_container(compose("config").control.hip_pid)
    assert dataclasses.asdict(HipGains()) == gains
    assert HipGains.defaults_file == "control/default.yaml:hip_pid"


CONF = Path(str(files("morti_lab.conf")))


@pytest.mark.parametrize("path", sorted(str(p.relative_to(CONF)) for p in CONF.rglob("*.yaml")))
def test_defaults_are_read_as_omegaconf_reads_the_file(path: str) -> None:
    expected = OmegaConf.to_container(OmegaConf.load(CONF / path), resolve=False)
    assert read_yaml((CONF / path).read_text(encoding="utf-8")) == (expected or None)
