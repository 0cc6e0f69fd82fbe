"""The pendulum toy example (S5, Fig. S2): the PD-driven pendulum needs least power where the
commanded frequency meets its natural frequency f_n = (1/2π)·sqrt(g/l)."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_module

from morti_lab.app import run_task
from morti_lab.config import ConfigError
from morti_lab.run_spec import validate_run
from morti_lab.tasks.pendulum import PendulumOptions, natural_frequency, sweep


def pendulum_config(*overrides: str):
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        return compose("config", overrides=["task=pendulum", *overrides])


def test_defaults_are_the_papers_pendulum():
    options = validate_run(pendulum_config()).task.options
    assert (options.mass, options.length, options.amplitude) == (1.0, 0.5, 30.0)
    assert (options.kp, options.kd) == (50.0, 0.7)
    assert natural_frequency(options) == pytest.approx(math.sqrt(9.81 / 0.5) / (2 * math.pi))
    assert natural_frequency(options) == pytest.approx(0.705, abs=5e-4)


def test_least_power_sits_at_the_natural_frequency():
    options = PendulumOptions()
    frequency, power = sweep(options)
    step = frequency[1] - frequency[0]
    least = frequency[np.argmin(power)]
    assert abs(least - natural_frequency(options)) <= max(step, 0.02 * natural_frequency(options))
    assert power.min() < 0.2 * np.interp(0.35, frequency, power)
    assert power.min() < 0.05 * np.interp(1.4, frequency, power)


@pytest.mark.slow
def test_a_large_swing_lowers_the_frequency_of_least_power():
    """A 60° swing oscillates about 7 % slower than a small one (the free pendulum's period
    grows with amplitude), and the power minimum follows it."""
    narrow = dict(f_min=0.6, f_max=0.75, n_frequencies=31)
    small = sweep(PendulumOptions(amplitude=5.0, **narrow))
    large = sweep(PendulumOptions(amplitude=60.0, **narrow))
    f_n = natural_frequency(PendulumOptions())
    assert small[0][np.argmin(small[1])] == pytest.approx(f_n, abs=0.005)
    assert large[0][np.argmin(large[1])] == pytest.approx(0.657, abs=0.006)


@pytest.mark.slow
def test_task_writes_the_sweep_its_facts_and_figure(tmp_path):
    run_task(pendulum_config("task.n_frequencies=61", "task.f_min=0.4", "task.f_max=1.0"),
             tmp_path)
    table = pd.read_csv(tmp_path / "pendulum.csv")
    assert list(table.columns) == ["frequency_hz", "mean_abs_power_w"]
    assert len(table) == 61
    facts = json.loads((tmp_path / "pendulum.json").read_text())
    assert facts["natural_frequency_hz"] == pytest.approx(0.7049, abs=1e-3)
    assert facts["min_power_frequency_hz"] == pytest.approx(
        table.loc[table["mean_abs_power_w"].idxmin(), "frequency_hz"])
    assert abs(facts["min_power_frequency_hz"] - facts["natural_frequency_hz"]) <= 0.011
    for suffix in ("png", "pdf"):
        assert (tmp_path / f"figS2_pendulum.{suffix}").stat().st_size > 1000


@pytest.mark.parametrize("override, key", [
    ("task.f_max=0.1", "task.f_max"),
    ("task.settle_s=19.5", "task.settle_s"),
    ("task.dt=0.1", "task.dt"),
    ("task.mass=0", "task.mass"),
])
def test_bad_sweeps_are_refused_naming_the_key(override, key):
    with pytest.raises(ConfigError, match=f"^{key}="):
        validate_run(pendulum_config(override))
