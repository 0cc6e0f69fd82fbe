"""morti-hardware writes every default once, in the YAML files of ``morti_hardware/conf/`` (in the
wheel): the schemas read them (``@defaults_from``) and the entry point stores them as they are
in Hydra's ConfigStore."""

from __future__ import annotations

import dataclasses
from importlib.resources import files

import pytest
from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from morti_hardware import plugin
from morti_hardware.options import CONFIG_PACKAGE, HardwareOptions
from morti_hardware.task_options import Sim2RealOptions, ValidationOptions
from morti_lab.config import build, read_yaml

NODES = {"backend/hardware.yaml": HardwareOptions,
         "task/hardware_validation.yaml": ValidationOptions,
         "task/sim2real.yaml": Sim2RealOptions}


@pytest.mark.parametrize(("path", "schema"), NODES.items(), ids=list(NODES))
def test_the_schema_reads_its_defaults_from_its_file_and_the_store_holds_that_file(path, schema):
    assert schema.defaults_file == path
    values = read_yaml((files(CONFIG_PACKAGE) / path).read_text(encoding="utf-8"))
    fields = {f.name: f for f in dataclasses.fields(schema)}
    assert list(fields) == [k for k in values if k != "name"]
    for name, field in fields.items():
        default = (field.default_factory() if field.default_factory is not dataclasses.MISSING
                   else field.default)
        if values[name] == "???":
            assert default is dataclasses.MISSING, name
        else:
            assert (list(default) if isinstance(default, tuple) else default) == values[name]
    plugin.register()
    group, name = path.removesuffix(".yaml").split("/")
    stored = ConfigStore.instance().load(path).node
    assert OmegaConf.to_container(stored) == values and values["name"] == name
    assert group in ("backend", "task")


def test_yaml_lists_and_mappings_come_back_as_the_fields_types():
    options = HardwareOptions(bus="emulated")
    assert options.faults == () and isinstance(options.faults, tuple)
    assert options.fault_rates == {} and options.max_hip_current is None
    assert options.fault_rates is not HardwareOptions(bus="emulated").fault_rates
    built = build(HardwareOptions, {"bus": "emulated", "faults": ["late_loop"]}, "backend")
    assert built.faults == ("late_loop",) and isinstance(built.control_hz, float)
