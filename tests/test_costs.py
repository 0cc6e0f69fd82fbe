"""Cost terms S18–S23, the weighted sum S24, the failure rules of S4 and the rollout metrics,
each on a synthetic trace whose answer is known."""

from __future__ import annotations

import math
from importlib.resources import files
from types import SimpleNamespace

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from morti_lab import LEGS, registry
from morti_lab.config import ConfigError, RangeError, Section, build
from morti_lab.costs import (
    FailureRules,
    evaluate_cost,
    normalized_torque,
    reflex_activity,
    rollout_metrics,
)
from morti_lab.costs.signals import autocorrelation, event_rate, stride_slices
from morti_lab.costs.terms import FeedbackOptions, distance_travelled
from morti_lab.reflexes.base import recorded_reflex_names
from morti_lab.results.trace import FREE_COLUMNS, Trace, trace_columns

DT = 0.002  # s, one control tick
FREQUENCY = 1.0  # Hz, CPG frequency of the synthetic gait
ENTRAINMENT = 10.0  # s
TROT_OFFSETS = {"FL": 0.0, "FR": 0.5, "HL": 0.5, "HR": 0.0}  # stride fractions


def make_trace(
    duration: float = 20.0,
    *,
    speed: float = 0.54,
    pitch_amplitude_deg: float = 2.0,
    pitch_frequency: float = FREQUENCY,
    duty_factor: float = 0.56,
    height: float = 0.35,
) -> Trace:
    """A clean trot: x at constant speed, sinusoidal pitch, one stance per stride and leg."""
    t = np.arange(round(duration / DT)) * DT
    columns = {name: np.zeros(len(t)) for name in trace_columns()}
    columns["t"] = t
    columns["x"] = speed * t
    columns["z"] = np.full(len(t), height)
    columns["pitch"] = pitch_amplitude_deg * np.sin(2 * np.pi * pitch_frequency * t)
    for leg in LEGS:
        cycle = np.mod(FREQUENCY * t + TROT_OFFSETS[leg], 1.0)
        columns[f"phase_{leg}"] = 2 * np.pi * cycle
        columns[f"contact_{leg}"] = (cycle < duty_factor).astype(float)
        columns[f"hip_torque_{leg}"] = np.full(len(t), 0.5)
        columns[f"knee_torque_{leg}"] = np.full(len(t), -1.0)
    return Trace(columns, {"control_dt": DT})


def paper_cost(**failure: float) -> SimpleNamespace:
    """The cost of conf/cost/paper.yaml, built the way the run spec builds it."""
    conf = files("morti_lab.conf")
    run = OmegaConf.create({"robot": OmegaConf.load(conf / "robot" / "morti.yaml"),
                            "cost": OmegaConf.load(conf / "cost" / "paper.yaml")})
    values = OmegaConf.to_container(run.cost, resolve=True)  # Morti's reference sizes
    terms = {}
    for name, options in values["terms"].items():
        plugin = registry.get("cost_term", name)
        terms[name] = Section(plugin, build(plugin.schema, options, f"cost.terms.{name}"))
    rules = build(FailureRules, {**values["failure"], **failure}, "cost.failure")
    return SimpleNamespace(terms=terms, failure_penalty=values["failure_penalty"], failure=rules)


def term(name: str, window: Trace, **options: float) -> float:
    """The unweighted J of term ``name`` on ``window`` at the synthetic CPG frequency."""
    plugin = registry.get("cost_term", name)
    return plugin.factory(plugin.schema(**options), window, frequency=FREQUENCY)


def evaluated(trace: Trace) -> Trace:
    return trace.window(ENTRAINMENT)


def set_periodic(trace: Trace, column: str, legs: tuple[str, ...], fraction: float) -> None:
    """Column on for the first ``fraction`` of every stride, for the given legs."""
    ticks_per_stride = round(1.0 / (FREQUENCY * DT))
    tick = np.rint(trace["t"] / DT).astype(int) % ticks_per_stride
    on = (tick < round(fraction * ticks_per_stride)).astype(float)
    for leg in legs:
        trace.columns[f"{column}_{leg}"] = on.copy()


# --- S18 feedback ------------------------------------------------------------------------------


def test_feedback_is_the_mean_active_fraction_per_leg_summed_over_reflexes():
    trace = make_trace()
    set_periodic(trace, "reflex_ltd", ("FL",), 0.10)
    set_periodic(trace, "reflex_eto", LEGS, 0.05)
    # FL: 0.10 + 0.05; the other legs 0.05 -> mean over legs 0.075
    assert term("feedback", evaluated(trace)) == pytest.approx(0.075, abs=1e-3)
    assert term("feedback", evaluated(trace), reflexes=("ltd",)) == pytest.approx(0.025, abs=1e-3)


def test_feedback_is_zero_without_reflex_activity():
    assert term("feedback", evaluated(make_trace())) == 0.0


def test_feedback_names_a_missing_reflex_column():
    trace = make_trace()
    for leg in LEGS:
        del trace.columns[f"reflex_lto_{leg}"]
    with pytest.raises(ValueError, match="reflex_lto"):
        term("feedback", evaluated(trace), reflexes=("ltd", "lto"))


def test_feedback_counts_every_recorded_reflex_with_its_weight():
    trace = make_trace()
    for leg in LEGS:
        trace.columns[f"reflex_stumble_{leg}"] = np.zeros(len(trace))
    set_periodic(trace, "reflex_stumble", LEGS, 0.20)
    set_periodic(trace, "reflex_ltd", LEGS, 0.10)
    assert term("feedback", evaluated(trace)) == pytest.approx(0.30, abs=1e-3)
    halved = term("feedback", evaluated(trace), reflex_weights={"ltd": 0.5})
    assert halved == pytest.approx(0.25, abs=1e-3)


def test_a_reflex_weight_for_an_unknown_reflex_is_refused():
    with pytest.raises(ConfigError, match=r"reflex_weights.ltdd=0.5: unknown reflex \(did you "
                                          r"mean 'ltd'\?\)"):
        build(FeedbackOptions, {"reflex_weights": {"ltdd": 0.5}}, "cost.terms.feedback")


# --- S19 distance ------------------------------------------------------------------------------


def test_distance_reads_the_body_position_from_the_rollout_start():
    """S19 "we use body position": x at the window's end from where the rollout started."""
    trace = make_trace(speed=0.27)
    window = evaluated(trace)
    position = window["x"][-1] - trace["x"][0]
    assert window.meta["x_start"] == trace["x"][0]
    assert position == pytest.approx(5.4, abs=0.01)
    assert term("distance", window) == pytest.approx(1.0 / position)
    assert 9.0 * term("distance", window) == pytest.approx(1.67, abs=0.01)


def test_distance_reads_an_x_start_recorded_apart_from_the_rows():
    trace = make_trace(speed=0.27)
    trace.meta["x_start"] = -0.6  # the body stood 0.6 m behind the first recorded row
    window = evaluated(trace)
    assert term("distance", window) == pytest.approx(1.0 / (window["x"][-1] + 0.6))


def test_distance_origin_window_reads_the_travel_inside_the_window():
    window = evaluated(make_trace(speed=0.54))
    travelled = window["x"][-1] - window["x"][0]
    assert travelled == pytest.approx(5.4, abs=0.01)
    assert term("distance", window, origin="window") == pytest.approx(1.0 / travelled)
    assert term("distance", window) == pytest.approx(1.0 / (2 * travelled), rel=0.01)


def test_distance_origin_must_be_start_or_window():
    with pytest.raises(RangeError, match="origin.*start, window"):
        term("distance", evaluated(make_trace()), origin="end")


def test_distance_is_infinite_without_forward_travel():
    assert term("distance", evaluated(make_trace(speed=-0.1))) == math.inf


# --- S21-S23 periodicity -----------------------------------------------------------------------


def test_periodicity_is_zero_for_pitch_at_the_cpg_frequency():
    assert term("periodicity", evaluated(make_trace())) == pytest.approx(0.0, abs=0.01)


def test_periodicity_accepts_two_pitch_oscillations_per_stride_up_to_max_harmonic():
    window = evaluated(make_trace(pitch_frequency=2 * FREQUENCY))
    assert term("periodicity", window) == pytest.approx(0.0, abs=0.01)
    assert term("periodicity", window, max_harmonic=1) == pytest.approx(FREQUENCY, abs=0.01)


def test_periodicity_ignores_a_pitch_that_drifts_linearly():
    trace = make_trace()
    trace.columns["pitch"] = trace["pitch"] + 3.0 * trace["t"]  # 3 deg/s on a 2 deg oscillation
    assert term("periodicity", evaluated(trace)) == pytest.approx(0.0, abs=0.01)
    trace.columns["pitch"] = 3.0 * trace["t"] - 40.0  # drift alone: a still body
    assert term("periodicity", evaluated(trace)) == 0.0


def test_periodicity_measures_a_frequency_mismatch():
    window = evaluated(make_trace(pitch_frequency=1.3 * FREQUENCY))
    assert term("periodicity", window) == pytest.approx(0.3, abs=0.02)


def test_periodicity_of_a_half_stride_rhythm_is_penalised():
    window = evaluated(make_trace(pitch_frequency=0.5 * FREQUENCY))
    assert term("periodicity", window) == pytest.approx(0.5, abs=0.02)


def test_periodicity_of_noise_is_the_cpg_frequency():
    trace = make_trace()
    trace.columns["pitch"] = np.random.default_rng(0).normal(0.0, 2.0, len(trace))
    assert term("periodicity", evaluated(trace)) == pytest.approx(FREQUENCY)


def test_periodicity_of_a_still_body_is_zero():
    assert term("periodicity", evaluated(make_trace(pitch_amplitude_deg=0.0))) == 0.0


# --- S20 contact -------------------------------------------------------------------------------


@pytest.mark.parametrize("start", [ENTRAINMENT, ENTRAINMENT + 0.3, ENTRAINMENT + 0.77])
def test_contact_is_zero_for_one_stance_per_stride(start):
    assert term("contact", make_trace().window(start)) == pytest.approx(0.0, abs=0.01)


def test_contact_counts_an_extra_stance_per_stride():
    trace = make_trace()
    cycle = np.mod(FREQUENCY * trace["t"], 1.0)
    lifted = (cycle >= 0.20) & (cycle < 0.25)  # FL skips once in the middle of each stance
    trace.columns["contact_FL"] = np.where(lifted, 0.0, trace["contact_FL"])
    # FL: 4 switches per stride, 2 too many; mean over the four legs: 0.5
    assert term("contact", evaluated(trace)) == pytest.approx(0.5, abs=0.01)


def test_contact_penalises_a_dragging_foot():
    trace = make_trace()
    trace.columns["contact_HR"] = np.ones(len(trace))
    assert term("contact", evaluated(trace)) == pytest.approx(0.5, abs=0.01)


# --- S23 pitch ---------------------------------------------------------------------------------


def test_pitch_is_the_mean_stride_range_in_radians():
    window = evaluated(make_trace(pitch_amplitude_deg=2.0))
    assert term("pitch", window) == pytest.approx(math.radians(4.0), rel=1e-3)
    weight = paper_cost().terms["pitch"].options.weight
    assert weight * term("pitch", window) == pytest.approx(0.80, rel=1e-3)


def test_pitch_range_is_averaged_over_strides():
    trace = make_trace(pitch_amplitude_deg=1.0)
    late = trace["t"] >= 15.0
    trace.columns["pitch"] = np.where(late, 3.0 * trace["pitch"], trace["pitch"])
    # five strides of 2° range, five of 6°: mean 4°
    assert term("pitch", evaluated(trace)) == pytest.approx(math.radians(4.0), rel=1e-3)


# --- S24 total and the failure rules of S4 -----------------------------------------------------


def test_total_is_the_weighted_sum_of_the_terms():
    trace = make_trace()
    set_periodic(trace, "reflex_etd", LEGS, 0.03)
    cost = paper_cost()
    result = evaluate_cost(trace, cost, FREQUENCY, ENTRAINMENT)
    assert not result.failed and result.fell_at_s is None and result.failure_reason is None
    assert set(result.terms) == {"feedback", "distance", "periodicity", "contact", "pitch"}
    for name, raw in result.raw_terms.items():
        assert result.terms[name] == pytest.approx(cost.terms[name].options.weight * raw)
    assert result.cost == pytest.approx(sum(result.terms.values()))
    assert result.terms["feedback"] == pytest.approx(6.0 * 0.03, abs=1e-3)
    assert result.terms["distance"] == pytest.approx(9.0 / (0.54 * 20.0), abs=0.01)
    assert result.evaluated_s == pytest.approx((ENTRAINMENT, 20.0))


def test_every_registered_term_accepts_its_defaults_on_a_nominal_trace():
    trace = make_trace()
    for name in FREE_COLUMNS:  # a free mount's columns, which its terms (roll, lateral) read
        trace.columns[name] = np.zeros(len(trace))
    window = evaluated(trace)
    for name in registry.names("cost_term"):
        plugin = registry.get("cost_term", name)
        options = plugin.schema()
        assert options.weight >= 0.0, name
        assert math.isfinite(plugin.factory(options, window, frequency=FREQUENCY)), name


def test_the_paper_config_carries_table_s3_weights():
    cost = paper_cost()
    weights = {name: section.options.weight for name, section in cost.terms.items()}
    assert weights == pytest.approx(
        {
            "feedback": 6.0,
            "distance": 9.0,
            "periodicity": 2.0,
            "contact": 0.5,
            "pitch": 180.0 / (5.0 * math.pi),
        }
    )
    assert cost.failure_penalty == 100.0


def test_the_composed_run_spec_carries_the_cost_and_evaluates():
    from morti_lab.run_spec import validate_run

    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", overrides=["task=plugins", "cost.failure.max_pitch_deg=45"])
    spec = validate_run(cfg)
    assert spec.cost.failure.max_pitch_deg == 45.0
    trace = make_trace()
    trace.columns["pitch"] = np.where(trace["t"] >= 16.0, 50.0, trace["pitch"])
    result = evaluate_cost(trace, spec.cost, FREQUENCY, ENTRAINMENT)
    assert not result.failed and result.fell_at_s == pytest.approx(16.0)
    assert result.cost == pytest.approx(sum(result.terms.values()))


def test_failure_options_are_checked_when_built():
    with pytest.raises(ConfigError, match="cost.failure.max_pitch"):
        build(FailureRules, {"max_pitch": 30.0}, "cost.failure")
    with pytest.raises(ConfigError, match="cost.failure.min_height_m"):
        build(FailureRules, {"min_height_m": -1.0}, "cost.failure")


@pytest.mark.parametrize(("column", "value"), [("pitch", 75.0), ("pitch", -61.0), ("z", 0.05)])
def test_a_fall_before_the_end_of_entrainment_costs_the_penalty(column, value):
    trace = make_trace()
    trace.columns[column] = np.where(trace["t"] >= 5.0, value, trace[column])
    result = evaluate_cost(trace, paper_cost(), FREQUENCY, ENTRAINMENT)
    assert result.failed and result.cost == 100.0
    assert result.fell_at_s == pytest.approx(5.0)
    assert "entrainment" in result.failure_reason
    assert all(math.isnan(v) for v in result.terms.values())


@pytest.mark.parametrize("speed", [-0.1, 0.0, 0.009])
def test_backward_or_no_motion_costs_the_penalty(speed):
    result = evaluate_cost(make_trace(speed=speed), paper_cost(), FREQUENCY, ENTRAINMENT)
    assert result.failed and result.cost == 100.0 and result.fell_at_s is None
    assert "backward" in result.failure_reason


def test_the_backward_threshold_is_an_option():
    slow = make_trace(speed=0.009)  # 0.09 m over the evaluated 10 s
    result = evaluate_cost(slow, paper_cost(min_distance_m=0.0), FREQUENCY, ENTRAINMENT)
    assert not result.failed
    assert result.terms["distance"] == pytest.approx(9.0 / 0.18, rel=1e-3)  # x_body at 20 s


def test_a_fall_after_entrainment_is_evaluated_up_to_the_fall():
    cost = paper_cost()
    upright = evaluate_cost(make_trace(), cost, FREQUENCY, ENTRAINMENT)
    trace = make_trace()
    trace.columns["pitch"] = np.where(trace["t"] >= 15.0, 90.0, trace["pitch"])
    trace.columns["x"] = np.where(trace["t"] >= 15.0, np.nan, trace["x"])  # diverged after it
    result = evaluate_cost(trace, cost, FREQUENCY, ENTRAINMENT)
    assert not result.failed and result.failure_reason is None
    assert result.fell_at_s == pytest.approx(15.0)
    assert result.evaluated_s == pytest.approx((ENTRAINMENT, 15.0))
    assert result.raw_terms["distance"] == pytest.approx(1.0 / (0.54 * 15.0), rel=1e-3)
    assert result.terms["distance"] > upright.terms["distance"]
    assert result.terms["pitch"] == pytest.approx(upright.terms["pitch"], rel=1e-3)


def test_a_fall_right_after_entrainment_counts_as_no_progress():
    trace = make_trace()
    trace.columns["z"] = np.where(trace["t"] >= ENTRAINMENT + 0.1, 0.02, trace["z"])
    result = evaluate_cost(trace, paper_cost(), FREQUENCY, ENTRAINMENT)
    assert result.failed and result.cost == 100.0
    assert result.fell_at_s == pytest.approx(ENTRAINMENT + 0.1)


@pytest.mark.parametrize("column", ["x", "pitch", "knee_torque_HL", "t"])
def test_a_non_finite_trace_fails(column):
    trace = make_trace()
    trace.columns[column] = np.where(trace["t"] >= 12.0, np.nan, trace[column])
    result = evaluate_cost(trace, paper_cost(), FREQUENCY, ENTRAINMENT)
    assert result.failed and result.cost == 100.0
    assert "non-finite" in result.failure_reason and column in result.failure_reason


def test_diverged_physics_fails():
    result = evaluate_cost(make_trace(), paper_cost(), FREQUENCY, ENTRAINMENT, diverged=True)
    assert result.failed and result.cost == 100.0 and "diverged" in result.failure_reason


def test_a_trace_that_ends_during_entrainment_fails():
    result = evaluate_cost(make_trace(duration=8.0), paper_cost(), FREQUENCY, ENTRAINMENT)
    assert result.failed and result.cost == 100.0


def test_the_cpg_frequency_must_be_positive():
    with pytest.raises(ValueError, match="frequency"):
        evaluate_cost(make_trace(), paper_cost(), 0.0, ENTRAINMENT)


# --- metrics: eq. 1 and reflex activity ---------------------------------------------------------


def test_normalized_torque_of_constant_torques_and_speed():
    # Σ_legs (|0.5| + |-1.0|) / 0.5 m/s = 4 · 1.5 / 0.5
    assert normalized_torque(evaluated(make_trace(speed=0.5))) == pytest.approx(12.0)


def test_normalized_torque_is_undefined_without_forward_motion():
    assert math.isnan(normalized_torque(evaluated(make_trace(speed=0.0))))


def test_reflex_activity_is_the_percent_of_time_averaged_over_legs():
    trace = make_trace()
    set_periodic(trace, "reflex_ltd", LEGS, 0.07)
    set_periodic(trace, "reflex_etd", ("FL", "HR"), 0.10)
    activity = reflex_activity(evaluated(trace))
    assert activity == pytest.approx({"ltd": 7.0, "etd": 5.0, "eto": 0.0, "lto": 0.0}, abs=0.05)


def test_a_third_party_reflex_is_counted_where_the_trace_records_it(third_party_reflex):
    built_ins = ("ltd", "etd", "eto", "lto")
    assert trace_columns() == trace_columns(built_ins)  # registered, not enabled: not recorded
    assert set(reflex_activity(evaluated(make_trace()))) == set(built_ins)
    recorded = recorded_reflex_names([third_party_reflex])
    assert recorded == (*built_ins, third_party_reflex)
    trace = make_trace()
    set_periodic(trace, f"reflex_{third_party_reflex}", LEGS, 0.2)  # enabled: recorded last
    assert list(trace.columns) == trace_columns(recorded)
    activity = reflex_activity(evaluated(trace))
    assert list(activity) == list(recorded)
    assert activity[third_party_reflex] == pytest.approx(20.0, abs=0.05)


def test_rollout_metrics_cover_the_window_up_to_end_s():
    trace = make_trace(speed=0.5)
    metrics = rollout_metrics(trace, entrainment_s=ENTRAINMENT, end_s=15.0)
    assert metrics["distance_m"] == pytest.approx(0.5 * 5.0, abs=0.01)
    assert metrics["normalized_torque"] == pytest.approx(12.0)
    assert set(metrics["reflex_activity"]) == {"ltd", "etd", "eto", "lto"}
    full = rollout_metrics(trace, entrainment_s=ENTRAINMENT)
    assert full["distance_m"] == pytest.approx(0.5 * 10.0, abs=0.01)


# --- edge cases of the signal helpers (each found by a surviving mutant) ------------------------


def test_normalized_torque_needs_two_rows_and_is_nan_for_none():
    trace = make_trace(duration=0.004)  # two rows, 2 ms apart, moving forward
    window = trace.window(0.0)
    assert len(window) == 2
    expected = 4 * (0.5 + 1.0) / 0.54  # Σ_legs mean|τ| over the body speed
    assert normalized_torque(window) == pytest.approx(expected, rel=1e-6)
    assert math.isnan(normalized_torque(trace.window(1.0)))  # empty: no time has passed


@pytest.mark.parametrize(("start", "end"), [(0.0, None), (0.5, 0.8), (0.502, 0.5021),
                                            (0.8, 0.5), (2.0, None), (-1.0, 0.002)])
def test_a_window_holds_the_rows_from_start_up_to_end_whatever_the_time_order(start, end):
    trace = make_trace(duration=1.0)
    t = trace["t"]
    wanted = (t >= start) & (t < (np.inf if end is None else end))
    window = trace.window(start, end)
    assert np.array_equal(window["t"], t[wanted])
    assert np.array_equal(window["x"], trace["x"][wanted])
    shuffled = Trace({k: v[::-1].copy() for k, v in trace.columns.items()}, dict(trace.meta))
    back = shuffled.window(start, end)  # time running backward: masked, the same rows
    assert np.array_equal(np.sort(back["t"]), t[wanted])


def test_an_empty_window_travels_no_distance():
    assert distance_travelled(make_trace(duration=1.0).window(5.0)) == 0.0


def test_strides_are_whole_strides_from_the_window_start():
    t = 10.0 + np.arange(round(10.5 / DT)) * DT  # 10.5 s starting at 10 s
    strides = stride_slices(t, FREQUENCY)
    assert len(strides) == 10
    assert all(s.stop - s.start == round(1.0 / DT) for s in strides)


def test_autocorrelation_of_a_constant_signal_is_zero():
    assert np.all(autocorrelation(np.zeros(100)) == 0.0)


def test_event_rate_of_too_few_events_in_an_empty_window_is_zero():
    assert event_rate(np.array([]), 0.0, FREQUENCY) == 0.0
    assert event_rate(np.array([2.0]), 4.0, FREQUENCY) == pytest.approx(0.25)
    assert event_rate(np.array([0.2]), 0.5, FREQUENCY) == pytest.approx(2.0)


def test_a_missing_reflex_column_says_none_are_recorded():
    trace = make_trace()
    for name in ("ltd", "etd", "eto", "lto"):
        for leg in LEGS:
            del trace.columns[f"reflex_{name}_{leg}"]
    with pytest.raises(ValueError, match="reflexes recorded: none"):
        term("feedback", evaluated(trace))


def test_no_motion_fails_even_with_a_zero_threshold():
    result = evaluate_cost(make_trace(speed=0.0), paper_cost(min_distance_m=0.0), FREQUENCY, 10.0)
    assert result.failed and "backward motion: at most 0 m" in result.failure_reason


def test_an_evaluated_window_of_two_rows_is_scored_and_of_one_is_not():
    cost = paper_cost(min_distance_m=0.0)
    two = evaluate_cost(make_trace(duration=ENTRAINMENT + 2 * DT), cost, FREQUENCY, ENTRAINMENT)
    assert "fewer than 2 rows" not in (two.failure_reason or "")
    one = evaluate_cost(make_trace(duration=ENTRAINMENT + DT), cost, FREQUENCY, ENTRAINMENT)
    assert one.failed and "fewer than 2 rows" in one.failure_reason
