"""The operator's gate and the fall envelope of a campaign on a real machine, on their own (the
campaigns on the emulated robot are in the hardware plugin's tests)."""

from __future__ import annotations

import io
import logging
import math
import sys

import pytest
from hydra import compose, initialize_config_module

from morti_lab.campaign.safety import (
    ENVELOPE_REASON,
    FallEnvelope,
    OperatorGate,
    loop_summary,
)
from morti_lab.config import ConfigError
from morti_lab.optimizers.random_search import RandomSearch
from morti_lab.optimizers.space import SearchSpace
from morti_lab.run_spec import validate_run

SPACE = SearchSpace.from_config({"hip_amplitude": [0.0, 20.0]})


class FallModel(RandomSearch):
    """Random proposals; a fall is predicted where the hip amplitude is above 10 deg."""

    def __init__(self, probabilities: tuple[float, float] = (0.1, 0.9)) -> None:
        super().__init__(SPACE, seed=0, initial_random=1)
        self.probabilities = probabilities
        self.asked_for: list[dict[str, float]] = []

    def fall_probability(self, points):
        self.asked_for.extend(dict(p) for p in points)
        low, high = self.probabilities
        return [high if p["hip_amplitude"] > 10.0 else low for p in points]


class Answers:
    """An operator who gives ``answers`` in turn and notes each prompt."""

    def __init__(self, *answers: str) -> None:
        self.answers = list(answers)
        self.prompts: list[str] = []

    def __call__(self, prompt: str) -> str:
        self.prompts.append(prompt)
        return self.answers.pop(0)


def test_gate_each_asks_before_every_rollout():
    operator = Answers("\n", "\n", "\n")
    gate = OperatorGate("each", operator)
    gate.before(0, 3, None)
    gate.before(1, 3, "fault: fall stop")
    gate.before(2, 3, None)
    assert len(operator.prompts) == 3 and gate.prompts == 3
    assert operator.prompts[0].startswith("rollout 0 of 3: press Enter")
    assert operator.prompts[1].startswith("rollout 0 failed (fault: fall stop)")


def test_gate_failures_asks_only_after_a_failed_rollout():
    operator = Answers("\n")
    gate = OperatorGate("failures", operator)
    gate.before(0, 3, None)
    gate.before(1, 3, "estopped: e-stop (key)")
    gate.before(2, 3, None)
    assert len(operator.prompts) == 1 and "rollout 1 of 3" in operator.prompts[0]


def test_gate_none_never_asks():
    def never(prompt: str) -> str:
        raise AssertionError("asked")

    gate = OperatorGate("none", never)
    for index in range(3):
        gate.before(index, 3, "fault")
    assert not gate.active and gate.prompts == 0


@pytest.mark.parametrize("answer", ["q\n", "stop"])
def test_the_operator_stops_the_campaign_at_the_gate(answer):
    with pytest.raises(KeyboardInterrupt):
        OperatorGate("each", Answers(answer)).before(0, 3, None)


def test_the_gate_reads_stdin_and_a_closed_one_stops(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdin", io.StringIO("\n"))
    gate = OperatorGate("each")
    gate.before(0, 2, None)
    assert "rollout 0 of 2: press Enter" in capsys.readouterr().err
    with pytest.raises(KeyboardInterrupt):  # stdin at its end
        gate.before(1, 2, None)


def test_the_envelope_rejects_a_proposal_above_the_limit():
    envelope, model = FallEnvelope(0.5), FallModel()
    assert envelope.rejection(model, {"hip_amplitude": 5.0}, 0) is None
    reason = envelope.rejection(model, {"hip_amplitude": 15.0}, 0)
    assert reason == (f"{ENVELOPE_REASON}: predicted fall probability 0.9 above "
                      "task.max_fall_probability=0.5")
    assert model.asked_for == [{"hip_amplitude": 5.0}, {"hip_amplitude": 15.0}]
    assert envelope.unchecked == 0


def test_the_envelope_rejects_an_unknown_probability():
    model = FallModel((math.nan, math.nan))
    reason = FallEnvelope(0.5).rejection(model, {"hip_amplitude": 1.0}, 0)
    assert reason is not None and "nan" in reason


def test_the_fall_model_is_asked_once_the_random_rollouts_are_done():
    envelope, model = FallEnvelope(0.5, after=2), FallModel()
    assert envelope.rejection(model, {"hip_amplitude": 15.0}, 0) is None
    assert envelope.rejection(model, {"hip_amplitude": 15.0}, 1) is None
    assert envelope.rejection(model, {"hip_amplitude": 15.0}, 2) is not None
    assert model.asked_for == [{"hip_amplitude": 15.0}] and envelope.unchecked == 2


def test_without_a_limit_the_fall_model_is_not_asked():
    model = FallModel()
    assert FallEnvelope(None).rejection(model, {"hip_amplitude": 15.0}, 5) is None
    assert model.asked_for == [] and FallEnvelope(None).unchecked == 0


def test_an_optimiser_without_a_fall_model_is_said_once(caplog):
    envelope, optimizer = FallEnvelope(0.2, after=1), RandomSearch(SPACE, 0, 1)
    with caplog.at_level(logging.WARNING, logger="morti_lab.campaign.safety"):
        assert envelope.rejection(optimizer, {"hip_amplitude": 15.0}, 0) is None
        assert not caplog.records and not envelope.unmodelled  # a random rollout
        for done, value in enumerate((5.0, 15.0, 18.0), start=1):
            assert envelope.rejection(optimizer, {"hip_amplitude": value}, done) is None
    said = [r for r in caplog.records if "has no fall model" in r.getMessage()]
    assert len(said) == 1 and envelope.unmodelled and envelope.unchecked == 4
    assert "task.max_fall_probability=0.2 is not kept" in said[0].getMessage()


def composed(*overrides: str):
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        return compose("config", overrides=list(overrides))


def test_gate_and_limit_are_checked_when_composed():
    options = validate_run(composed()).task.options
    assert (options.gate, options.max_fall_probability) == ("none", 0.5)
    with pytest.raises(ConfigError, match=r"^task.gate=always: must be one of each, failures, "):
        validate_run(composed("task.gate=always"))
    with pytest.raises(ConfigError, match=r"^task.max_fall_probability=1.5: must lie in \[0, 1\]"):
        validate_run(composed("task.max_fall_probability=1.5"))
    unset = validate_run(composed("task.max_fall_probability=null")).task.options
    assert unset.max_fall_probability is None


def test_loop_summary_weighs_rollouts_by_their_ticks():
    loops = [{"loop": {"ticks": 100, "tick_p50_ms": 2.0, "tick_p99_ms": 2.1, "tick_max_ms": 3.0,
                       "overruns": 1, "worst_late_ms": 1.0}},
             {"loop": {"ticks": 300, "tick_p50_ms": 2.004, "tick_p99_ms": 2.5, "tick_max_ms": 9.0,
                       "overruns": 2, "worst_late_ms": 7.0}},
             {"loop": None}]
    summary = loop_summary(loops)
    assert summary == {"rollouts": 2, "ticks": 400, "tick_p50_ms_mean": pytest.approx(2.003),
                       "tick_p99_ms_max": 2.5, "tick_max_ms": 9.0, "overruns": 3,
                       "worst_late_ms": 7.0}
    assert loop_summary([]) is None
