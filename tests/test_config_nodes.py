"""Config nodes are composed through Hydra, so a plugin's ConfigStore nodes count like the
package's YAML files: a backend's section for task=parity, an optimiser's preset for the sweeper,
and the config node of a gait a plugin registered once."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from hydra import compose, initialize_config_module
from hydra.core.config_store import ConfigStore

from morti_lab.config import compose_option
from morti_lab.cpg.gaits import GaitConfig, register_gait, store_config_nodes
from morti_lab.run_spec import validate_run
from morti_lab.tasks.parity import backend_section

SCRATCH_NODES = {"backend": "scratch_node_sim", "optimizer": "scratch_tpe",
                 "gait": "scratch_amble"}


@pytest.fixture(autouse=True)
def scratch_config_store() -> Iterator[None]:
    """The nodes a test stores are gone after it."""
    yield
    repo = ConfigStore.instance().repo
    for group, name in SCRATCH_NODES.items():
        repo.get(group, {}).pop(f"{name}.yaml", None)


def test_a_group_file_is_composed() -> None:
    node = compose_option("backend", "pybullet")
    assert node is not None and node["name"] == "pybullet"
    assert compose_option("backend", "no_such_backend") is None


def test_parity_takes_a_plugins_config_store_node() -> None:
    ConfigStore.instance().store(group="backend", name="scratch_node_sim",
                                 node={"name": "scratch_node_sim", "timestep": 0.0005})
    section = backend_section({"backend": {"name": "mujoco"}}, "scratch_node_sim")
    assert section == {"name": "scratch_node_sim", "timestep": 0.0005}
    assert backend_section({"backend": {"name": "mujoco", "timestep": 0.002}}, "mujoco") == {
        "name": "mujoco", "timestep": 0.002}


def test_the_sweeper_takes_a_plugins_optimizer_preset() -> None:
    impl = pytest.importorskip("hydra_plugins.morti_sweeper._impl")
    ConfigStore.instance().store(group="optimizer", name="scratch_tpe",
                                 node={"name": "tpe", "n_ei_candidates": 7})
    section = impl.optimizer_section("scratch_tpe", {})
    assert section.name == "tpe" and section.options.n_ei_candidates == 7


def test_a_gait_registered_once_is_a_config_choice(scratch_registry: None) -> None:
    register_gait(GaitConfig(name="scratch_amble", phase_offsets=(0.0, 0.5, 0.25, 0.75)))
    store_config_nodes()
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", overrides=["gait=scratch_amble"])
    assert list(cfg.gait.phase_offsets) == [0.0, 0.5, 0.25, 0.75]
    spec = validate_run(cfg)
    assert spec.gait.name == "scratch_amble" and spec.gait.phase_offsets == (0.0, 0.5, 0.25, 0.75)
