"""The reflexes of supplement S3: each fires on a contact sequence made for it, stays silent on
the nominal one (contact exactly in the warped stance [0, π)) and on the sequences its timing
guards exclude (a touchdown bounce, contact while the swing knee still flexes, a foot that
starts in the air), and acts as described."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from morti_lab import registry
from morti_lab.backends.base import Observation
from morti_lab.config import Section
from morti_lab.control.controller import ControlConfig, Controller, InitialParams, MotorConstants
from morti_lab.cpg.params import CpgParams
from morti_lab.cpg.trajectories import TWO_PI
from morti_lab.reflexes.base import LegState, Reflex, recorded_reflex_names, reflex_names
from morti_lab.robots.morti import MortiOptions
from morti_lab.tasks.cpg import run_open_loop

MOTOR = MotorConstants.from_robot(MortiOptions())
"""Morti's motors and knee spring (conf/robot/morti.yaml)."""

SETTLED = ControlConfig(
    initial=InitialParams(hip_amplitude=None, knee_amplitude=None, frequency=None)
)
FL = 0
Contact = Callable[[np.ndarray], np.ndarray]


def reflexes(**options: dict) -> dict[str, Section]:
    chosen = {}
    for name in registry.names("reflex"):
        plugin = registry.get("reflex", name)
        chosen[name] = Section(plugin, plugin.schema(**options.get(name, {})))
    return chosen


def controller(
    chosen: dict[str, Section] | None = None, control: ControlConfig = SETTLED
) -> Controller:
    gait = registry.get("gait", "trot").factory()
    made = Controller(CpgParams(), gait, reflexes() if chosen is None else chosen, control, MOTOR)
    made.reset(initial_phases=[TWO_PI * offset for offset in gait.phase_offsets])
    return made


def nominal(warped: np.ndarray) -> np.ndarray:
    return warped < math.pi


@dataclass
class Run:
    warped: np.ndarray
    phase: np.ndarray
    knee_des: np.ndarray
    hip_enabled: np.ndarray
    hip_current: np.ndarray
    active: dict[str, np.ndarray]


def drive(made: Controller, contact: Contact, seconds: float = 2.0) -> Run:
    """Tick ``made`` with ``contact(warped_phase)`` as the measured contact; joints on target."""
    ticks = round(seconds / made.dt)
    obs = Observation()
    run = Run(
        np.empty((ticks, 4)),
        np.empty((ticks, 4)),
        np.empty((ticks, 4)),
        np.empty((ticks, 4), bool),
        np.empty((ticks, 4)),
        {name: np.empty((ticks, 4), bool) for name in made.reflex_active},
    )
    for tick in range(ticks):
        obs.contact[:] = contact(made.warped_phase.copy())
        obs.hip_angle[:] = made.hip_des
        obs.knee_angle[:] = made.knee_des
        command = made(obs)
        run.warped[tick], run.phase[tick], run.knee_des[tick] = (
            made.warped_phase,
            made.phase,
            made.knee_des,
        )
        run.hip_enabled[tick], run.hip_current[tick] = command.hip_enabled, command.hip_current
        for name, active in made.reflex_active.items():
            run.active[name][tick] = active
    return run


def only_front_left(changed: Callable[[float, bool], bool]) -> Contact:
    """Nominal contact, with the front-left leg's replaced by ``changed(warped, nominal)``."""

    def contact(warped: np.ndarray) -> np.ndarray:
        flags = nominal(warped)
        flags[FL] = changed(float(warped[FL]), bool(flags[FL]))
        return flags

    return contact


BUILT_INS = ("ltd", "etd", "eto", "lto")


def test_the_built_ins_and_the_enabled_reflexes_are_reported(third_party_reflex: str) -> None:
    chosen = reflexes()
    made = controller({"ltd": chosen["ltd"]})  # an ablation: the built-ins keep their arrays
    assert tuple(made.reflex_active) == BUILT_INS == recorded_reflex_names(["ltd"])
    assert all(a.shape == (4,) and a.dtype == bool for a in made.reflex_active.values())
    assert not made.reflex_active["etd"].any()
    # a third party's reflex registered but off is not reported; enabled, it comes last
    enabled = controller({"etd": chosen["etd"], third_party_reflex: chosen[third_party_reflex]})
    assert tuple(enabled.reflex_active) == (*BUILT_INS, third_party_reflex)
    obs = Observation()
    obs.contact[:] = [True, False, True, False]
    enabled(obs)
    assert enabled.reflex_active[third_party_reflex].tolist() == [True, False, True, False]


def test_recorded_reflexes_are_the_built_ins_and_the_enabled_ones(third_party_reflex: str) -> None:
    assert all(registry.builtin("reflex", name) for name in BUILT_INS)
    assert not registry.builtin("reflex", third_party_reflex)
    assert not registry.builtin("reflex", "no_such_reflex")
    assert third_party_reflex in reflex_names()
    assert recorded_reflex_names() == BUILT_INS
    assert recorded_reflex_names([third_party_reflex, "eto"]) == (*BUILT_INS, third_party_reflex)
    # an enabled reflex the registry does not know (built in code, not by name) comes last
    assert recorded_reflex_names(["unregistered", "ltd"]) == (*BUILT_INS, "unregistered")


@pytest.mark.parametrize(("shift", "overswing"), [(0.1, 0.13), (-0.3, -0.2), (0.5, 0.4)])
def test_all_silent_on_the_nominal_contact_sequence(shift: float, overswing: float) -> None:
    gait = registry.get("gait", "trot").factory()
    params = CpgParams(knee_phase_shift=shift, overswing=overswing)
    made = Controller(params, gait, reflexes(), ControlConfig(), MOTOR)
    made.reset(seed=5)  # from standing still, random phases
    trace = run_open_loop(made, 6.0)
    for name, active in trace.reflex_active.items():
        assert not active.any(), name


def test_late_touchdown_waits_for_contact() -> None:
    # The front-left foot finds no ground for the first 0.3 s of its stance.
    run = drive(controller(), lambda w: np.r_[False, nominal(w)[1:]], seconds=0.3)
    active = run.active["ltd"]
    waiting = run.warped[:-1, FL] >= CpgParams().overswing  # judged on the phase before the tick
    np.testing.assert_array_equal(active[1:, FL], waiting)
    assert not active[:, 1:].any()
    decay = registry.get("reflex", "ltd").schema().decay
    start = 2 * 0.56 * CpgParams().overswing  # oscillator phase of the desired touchdown
    # Nominally ω·0.3 s = 1.9 rad; waiting, at most ω·dt/(1 − δ_decay) past the touchdown.
    assert run.phase[-1, FL] < start + TWO_PI * 0.002 / (1.0 - decay) + 0.02
    steps = np.diff(run.phase[:, FL])
    assert steps[-1] < 0.01 * steps[0]  # φ̇ decays as δ_decay^b (S17)
    assert steps[-1] / steps[-2] == pytest.approx(decay, rel=0.01)


def test_late_touchdown_releases_on_contact_and_re_entrains() -> None:
    made = controller()
    drive(made, lambda w: np.r_[False, nominal(w)[1:]], seconds=0.3)
    run = drive(made, nominal, seconds=3.0)
    assert not run.active["ltd"][5:].any()
    error = np.angle(
        np.exp(1j * (run.phase[-1] - run.phase[-1, 0] - made.gait.phase_differences()[0]))
    )
    assert np.abs(error).max() < 0.01


def etd_window_opens() -> float:
    """Warped phase where the early-touchdown window opens for the default parameters: half-way
    through the knee window from φ_kneeShift = π(1 + δ_φ,knee) to the shifted touchdown
    2π + δ_overSwing (the knee turns from flexion to extension)."""
    params = CpgParams()
    onset = math.pi * (1.0 + params.knee_phase_shift)
    return onset + 0.5 * (TWO_PI + params.overswing - onset)


def test_early_touchdown_flexes_the_knee_and_disables_the_hip_until_the_wrap() -> None:
    touchdown = 1.7 * math.pi
    assert touchdown > etd_window_opens()
    reference = drive(controller(), nominal)
    run = drive(controller(), only_front_left(lambda w, n: n or w >= touchdown))
    active = run.active["etd"][:, FL]
    # Contact is judged on the phase before the tick; the wrap to 2π ends the reflex.
    expected = (run.warped[:-1, FL] >= touchdown) & (run.warped[1:, FL] >= math.pi)
    np.testing.assert_array_equal(active[1:], expected)
    assert active.any() and not run.active["etd"][:, 1:].any()
    extra = np.degrees(run.knee_des[:, FL] - reference.knee_des[:, FL])
    np.testing.assert_allclose(extra[active], 5.0, atol=1e-9)
    np.testing.assert_allclose(extra[~active], 0.0, atol=1e-9)
    np.testing.assert_array_equal(run.hip_enabled[:, FL], ~active)
    assert (run.hip_current[active, FL] == 0.0).all()
    np.testing.assert_allclose(run.phase, reference.phase)  # no phase feedback


def test_early_touchdown_ignores_contact_while_the_knee_still_flexes() -> None:
    # A short contact in the first half of the knee window (the toe scuffing after lift-off)...
    opens = etd_window_opens()
    run = drive(controller(), only_front_left(lambda w, n: n or 1.2 * math.pi <= w < 1.4 * math.pi))
    assert not run.active["etd"].any()
    # ...but a contact that lasts into the knee's extension counts from where the window opens.
    run = drive(controller(), only_front_left(lambda w, n: n or w >= 1.2 * math.pi))
    active = run.active["etd"][:, FL]
    expected = (run.warped[:-1, FL] >= opens) & (run.warped[1:, FL] >= math.pi)
    np.testing.assert_array_equal(active[1:], expected)
    assert active.any()


def test_early_touchdown_needs_a_lift_off_first() -> None:
    run = drive(controller(), only_front_left(lambda w, n: True))  # foot never lifts
    assert not run.active["etd"].any()
    assert run.active["lto"][:, FL].any()


def test_early_touchdown_ignores_a_foot_that_starts_in_the_air() -> None:
    # The front-left leg starts in its swing with the foot in the air (no contact seen in this
    # cycle) and lands at 1.7π: no lift-off, no early touchdown. With a stance contact before
    # (up to 1.05π) the same landing is one.
    def started_in_swing(contact_until: float) -> Run:
        made = controller()
        gait = made.gait
        made.reset(initial_phases=[TWO_PI * offset + math.pi for offset in gait.phase_offsets])
        flags = only_front_left(lambda w, n: w < contact_until or w >= 1.7 * math.pi)
        return drive(made, flags, seconds=0.4)

    assert not started_in_swing(0.0).active["etd"].any()
    assert started_in_swing(1.05 * math.pi).active["etd"][:, FL].any()


def test_early_toe_off_re_times_the_knee_flexion() -> None:
    def lift_early(w: float, n: bool) -> bool:
        return n and not 0.5 * math.pi <= w < math.pi

    reference = drive(controller(), nominal)
    run = drive(controller(), only_front_left(lift_early))
    active = run.active["eto"][:, FL]
    lost = (run.warped[:-1, FL] >= 0.5 * math.pi) & (run.warped[:-1, FL] < math.pi)
    np.testing.assert_array_equal(active[1:], lost)
    assert active.any() and not run.active["eto"][:, 1:].any()
    offset = CpgParams().knee_offset
    flexed = np.degrees(run.knee_des[:, FL]) > offset + 1.0
    flexed_before = np.degrees(reference.knee_des[:, FL]) > offset + 1.0
    stance = run.warped[:, FL] < math.pi
    assert (flexed & stance).any()  # the knee flexes before the nominal toe-off
    assert not (flexed_before & stance & (run.warped[:, FL] > 0.5)).any()
    np.testing.assert_allclose(run.phase, reference.phase)


def test_early_toe_off_without_re_timing_only_measures() -> None:
    def lift_early(w: float, n: bool) -> bool:
        return n and not 0.5 * math.pi <= w < math.pi

    reference = drive(controller(), nominal)
    run = drive(controller(reflexes(eto={"retime_knee": False})), only_front_left(lift_early))
    assert run.active["eto"][:, FL].any()
    np.testing.assert_allclose(run.knee_des, reference.knee_des)


def test_early_toe_off_ignores_a_touchdown_bounce() -> None:
    # The foot bounces off the ground right after touchdown: no early toe-off, no re-timing.
    reference = drive(controller(), nominal)
    run = drive(controller(), only_front_left(lambda w, n: n and not 0.2 <= w < 0.3))
    assert not run.active["eto"].any()
    np.testing.assert_allclose(run.knee_des, reference.knee_des)


def test_early_toe_off_counts_a_loss_from_mid_stance() -> None:
    # Contact lost early in stance and not regained: early toe-off from ϕ = π/2 (the leg below
    # the hip) on, not before.
    run = drive(controller(), only_front_left(lambda w, n: n and not 0.3 <= w < math.pi))
    active = run.active["eto"][:, FL]
    previous = run.warped[:-1, FL]
    np.testing.assert_array_equal(active[1:], (previous >= 0.5 * math.pi) & (previous < math.pi))
    assert active.any()


def test_late_toe_off_measures_lasting_contact_without_deceleration() -> None:
    reference = drive(controller(), nominal)
    run = drive(controller(), only_front_left(lambda w, n: n or w < 1.5 * math.pi))
    active = run.active["lto"][:, FL]
    onset = math.pi * (1.0 + CpgParams().knee_phase_shift)  # desired toe-off: φ_kneeShift
    previous = run.warped[:-1, FL]
    np.testing.assert_array_equal(active[1:], (previous >= onset) & (previous < 1.5 * math.pi))
    assert active.any() and not run.active["lto"][:, 1:].any()
    np.testing.assert_allclose(run.phase, reference.phase)  # off by default, as in the paper


def test_late_toe_off_can_decelerate() -> None:
    reference = drive(controller(), nominal)
    run = drive(
        controller(reflexes(lto={"decelerate": True})),
        only_front_left(lambda w, n: n or w < 1.5 * math.pi),
    )
    lag = np.unwrap(reference.phase[:, FL]) - np.unwrap(run.phase[:, FL])
    assert lag.max() > 0.1


def test_disabled_reflexes_report_no_activity() -> None:
    run = drive(controller({}), only_front_left(lambda w, n: n or w < 1.5 * math.pi))
    assert not any(a.any() for a in run.active.values())


def test_reflex_interface_is_open_to_new_reflexes() -> None:
    class Always(Reflex):
        name = "always"

        def update(self, legs: LegState) -> None:
            for leg in range(4):
                self._set(leg, legs.contact[leg])

    reflex = Always()
    reflex.reset()
    legs = LegState()
    legs.contact = [True, False, True, False]
    reflex.update(legs)
    np.testing.assert_array_equal(reflex.active, [True, False, True, False])


@pytest.mark.parametrize(
    ("name", "field", "value"),
    [
        ("ltd", "decay", 1.5),
        ("ltd", "margin", 1.6),
        ("lto", "decay", -0.1),
        ("lto", "decay", 1.5),
        ("lto", "margin", 1.6),
        ("etd", "extra_knee_flexion", -5.0),
        ("etd", "extra_knee_flexion", 30.5),
        ("etd", "margin", 1.6),
        ("eto", "margin", 4.0),
        ("eto", "margin", 1.6),
        ("etd", "window_start", 1.5),
        ("eto", "earliest", 4.0),
        ("eto", "earliest", 3.2),
    ],
)
def test_reflex_options_are_range_checked(name: str, field: str, value: float) -> None:
    from morti_lab.config import RangeError

    with pytest.raises(RangeError, match=field):
        registry.get("reflex", name).schema(**{field: value})


@pytest.mark.parametrize(
    ("name", "field", "value"),
    [
        ("ltd", "decay", 1.0),
        ("ltd", "margin", 1.57),
        ("lto", "decay", 1.0),
        ("lto", "margin", 1.57),
        ("etd", "extra_knee_flexion", 30.0),
        ("etd", "extra_knee_flexion", 0.0),
        ("etd", "extra_knee_flexion", 0.5),
        ("etd", "margin", 1.57),
        ("etd", "window_start", 1.0),
        ("eto", "margin", 1.57),
        ("eto", "earliest", 3.14),
    ],
)
def test_reflex_options_accept_their_bounds(name: str, field: str, value: float) -> None:
    options = registry.get("reflex", name).schema(**{field: value})
    assert getattr(options, field) == value


def legs_at(phases: list[float], contact: list[bool]) -> LegState:
    legs = LegState()
    legs.phase[:] = phases
    legs.contact[:] = contact
    return legs


def test_late_touchdown_window_runs_from_its_margin_to_the_end_of_stance() -> None:
    from morti_lab.reflexes.ltd import LateTouchdown, LateTouchdownOptions

    ltd = LateTouchdown(LateTouchdownOptions(decay=0.9, margin=0.3))
    ltd.reset()
    # touchdown_end = 0: within the margin, past it, just before the end of stance, in swing
    legs = legs_at([0.25, 0.35, math.pi - 0.01, math.pi + 0.01], [False] * 4)
    ltd.update(legs)
    assert ltd.active.tolist() == [False, True, True, False]
    assert legs.phase_rate == pytest.approx([1.0, 0.9, 0.9, 1.0])


def test_early_toe_off_ignores_a_lift_off_within_its_margin_of_the_desired_toe_off() -> None:
    from morti_lab.reflexes.eto import EarlyToeOff, EarlyToeOffOptions

    eto = EarlyToeOff(EarlyToeOffOptions(retime_knee=False, margin=0.3))
    eto.reset()
    eto.update(legs_at([1.0] * 4, [True] * 4))  # every foot down in mid-stance
    # toe_off_start = π: before the margin, within it, before ``earliest`` (π/2), at the end
    lift = [math.pi - 0.35, math.pi - 0.25, 1.2, math.pi - 0.01]
    eto.update(legs_at(lift, [False] * 4))
    assert eto.active.tolist() == [True, False, False, False]


def test_early_toe_off_re_times_the_knee_onset_with_s7() -> None:
    from morti_lab.reflexes.eto import EarlyToeOff, EarlyToeOffOptions

    eto = EarlyToeOff(EarlyToeOffOptions())
    eto.reset()
    legs = legs_at([1.0] * 4, [True] * 4)
    legs.knee_phase_shift[:] = [0.1, 0.0, 0.9, 0.1]
    legs.touchdown_end[:] = [0.0, 0.0, 0.0, 2.6]
    eto.update(legs)
    legs.phase[:], legs.contact[:] = [2.0] * 4, [False] * 4
    eto.update(legs)
    s7 = 2.0 + 0.1 * (TWO_PI - 2.0)
    # S7 from the lift-off; no shift: at once; clipped to the nominal onset; at least touchdown_end
    assert legs.knee_onset == pytest.approx([s7, 2.0, math.pi, 2.6])
    legs.phase[:] = [2.1] * 4
    eto.update(legs)  # once per cycle: a later tick does not re-time again
    assert legs.knee_onset == pytest.approx([s7, 2.0, math.pi, 2.6])


def test_reflex_windows_include_their_first_phase() -> None:
    """The documented windows are half-open, [start, end): a phase exactly at the start counts."""
    from morti_lab.reflexes.etd import EarlyTouchdown, EarlyTouchdownOptions
    from morti_lab.reflexes.eto import EarlyToeOff, EarlyToeOffOptions
    from morti_lab.reflexes.lto import LateToeOff, LateToeOffOptions

    lto = LateToeOff(LateToeOffOptions())  # contact at toe_off_end = π is already late
    lto.reset()
    lto.update(legs_at([math.pi, math.pi - 1e-9, math.pi, 4.0], [True, True, False, True]))
    assert lto.active.tolist() == [True, False, False, True]

    eto = EarlyToeOff(EarlyToeOffOptions(retime_knee=False))  # a loss at ``earliest`` counts
    eto.reset()
    eto.update(legs_at([1.0] * 4, [True] * 4))
    eto.update(legs_at([math.pi / 2, math.pi / 2 - 1e-9, 2.0, 2.0], [False, False, True, False]))
    assert eto.active.tolist() == [True, False, False, True]

    etd = EarlyTouchdown(EarlyTouchdownOptions())  # contact where the window opens (1.5π)
    etd.reset()
    opens = math.pi + 0.5 * (TWO_PI - math.pi)
    for phase, contact in ((1.0, True), (math.pi, False)):
        etd.update(legs_at([phase] * 4, [contact] * 4))
    etd.update(legs_at([opens, opens - 1e-9, opens, 2 * math.pi - 0.1], [True, True, False, True]))
    assert etd.active.tolist() == [True, False, False, True]


def test_a_reflex_declares_its_kernel_in_its_own_class() -> None:
    from morti_lab.reflexes.base import declared_kernel
    from morti_lab.reflexes.ltd import LateTouchdown

    class Slower(LateTouchdown):
        """Another update: the built-in's kernel would not match it."""

    options = registry.get("reflex", "ltd").schema(decay=0.9, margin=0.2)
    assert declared_kernel(LateTouchdown(options)) == "late_touchdown"
    assert LateTouchdown(options).kernel_constants() == (0.9, 0.2)
    assert declared_kernel(Slower(options)) == ""
