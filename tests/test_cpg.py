"""The CPG: phase locking of every gait (S2, Table S4), warping (S3-S4), hip (S5) and knee
(S6-S12) trajectories, smooth transitions (S13) and starting from standing still."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from morti_lab import registry
from morti_lab.backends.base import Observation
from morti_lab.config import RangeError, Section
from morti_lab.control.controller import ControlConfig, Controller, InitialParams, MotorConstants
from morti_lab.cpg.gaits import GaitConfig
from morti_lab.cpg.params import CpgParams
from morti_lab.cpg.smoothing import Smoother
from morti_lab.cpg.trajectories import TWO_PI, KneeTiming, Warp, hip_angle, knee_angle, warp_phase
from morti_lab.robots.morti import MortiOptions
from morti_lab.tasks.cpg import phase_lock_error, run_open_loop

SETTLED = ControlConfig(
    initial=InitialParams(hip_amplitude=None, knee_amplitude=None, frequency=None)
)
"""Parameters start at their targets (no ramp from standing still)."""


def all_reflexes() -> dict[str, Section]:
    return {
        name: Section(registry.get("reflex", name), registry.get("reflex", name).schema())
        for name in registry.names("reflex")
    }


def make(
    params: CpgParams | None = None,
    gait: str | GaitConfig = "trot",
    control: ControlConfig = SETTLED,
    reflexes: dict[str, Section] | None = None,
) -> Controller:
    gait_config = registry.get("gait", gait).factory() if isinstance(gait, str) else gait
    return Controller(
        params or CpgParams(),
        gait_config,
        all_reflexes() if reflexes is None else reflexes,
        control,
        MotorConstants.from_robot(MortiOptions()),
    )


def gait_phases(gait: GaitConfig) -> list[float]:
    return [TWO_PI * offset for offset in gait.phase_offsets]


@pytest.mark.parametrize("gait", registry.names("gait"))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_gait_phase_locks_from_random_phases(gait: str, seed: int) -> None:
    controller = make(gait=gait, control=ControlConfig())
    controller.reset(seed)
    start = phase_lock_error(controller.phase.copy(), controller.gait.phase_differences())
    trace = run_open_loop(controller, 4.0)
    error = phase_lock_error(trace.phase[-1], controller.gait.phase_differences())
    assert np.abs(start).max() > 0.1  # the random start is not already locked
    assert np.abs(error).max() < 1e-3


@pytest.mark.parametrize("gait", registry.names("gait"))
def test_gait_phase_differences_are_antisymmetric(gait: str) -> None:
    phi = registry.get("gait", gait).factory().phase_differences()
    wrapped = np.angle(np.exp(1j * (phi + phi.T)))
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-12)


def test_trot_and_bound_match_table_s4() -> None:
    pi = math.pi
    trot = np.array([[0, -pi, -pi, 0], [pi, 0, 0, pi], [pi, 0, 0, pi], [0, -pi, -pi, 0]])
    bound = np.array([[0, 0, -pi, -pi], [0, 0, -pi, -pi], [pi, pi, 0, 0], [pi, pi, 0, 0]])
    for name, table in (("trot", trot), ("bound", bound)):
        phi = registry.get("gait", name).factory().phase_differences()
        np.testing.assert_allclose(np.angle(np.exp(1j * (phi - table))), 0.0, atol=1e-12)


def test_pace_and_walk_match_table_s4_corrected_to_antisymmetry() -> None:
    """S29 with its last row made the negative of the last column; S30 derived from its first
    row (Φ_jk = Φ_0k − Φ_0j), which differs from the printed table only in Φ_20 (π/2 there)."""
    pi = math.pi
    pace = np.array([[0, -pi, 0, -pi], [pi, 0, pi, 0], [0, -pi, 0, -pi], [pi, 0, pi, 0]])
    walk_row = np.array([0, -pi / 2, -pi, -3 * pi / 2])
    walk = walk_row[None, :] - walk_row[:, None]
    printed_walk = np.array(
        [
            [0, -pi / 2, -pi, -3 * pi / 2],
            [pi / 2, 0, -pi / 2, -pi],
            [pi / 2, pi / 2, 0, -pi / 2],
            [3 * pi / 2, pi, pi / 2, 0],
        ]
    )
    typo = np.zeros((4, 4), dtype=bool)
    typo[2, 0] = True
    np.testing.assert_allclose(np.angle(np.exp(1j * (walk - printed_walk)))[~typo], 0.0)
    for name, table in (("pace", pace), ("walk", walk)):
        phi = registry.get("gait", name).factory().phase_differences()
        np.testing.assert_allclose(np.angle(np.exp(1j * (phi - table))), 0.0, atol=1e-12)


def test_warp_maps_stance_to_first_half_and_swing_to_second() -> None:
    for duty in (0.3, 0.56, 0.8):
        warp = Warp(duty)
        assert warp_phase(0.0, warp) == 0.0
        assert warp_phase(TWO_PI * duty, warp) == pytest.approx(math.pi)
        assert warp_phase(TWO_PI * duty - 1e-9, warp) == pytest.approx(math.pi, abs=1e-6)
        assert warp_phase(TWO_PI - 1e-12, warp) == pytest.approx(TWO_PI)
        phases = np.linspace(0.0, TWO_PI, 1001, endpoint=False)
        assert np.all(np.diff([warp_phase(p, warp) for p in phases]) > 0.0)


@pytest.mark.parametrize(("front", "hind"), [(0.56, 0.56), (0.4, 0.7), (0.3, 0.5)])
def test_stance_share_equals_duty_factor(front: float, hind: float) -> None:
    controller = make(CpgParams(duty_factor_front=front, duty_factor_hind=hind))
    controller.reset(initial_phases=gait_phases(controller.gait))
    trace = run_open_loop(controller, 4.0)  # four whole cycles at 1 Hz
    warped = np.array(
        [
            [warp_phase(p, Warp(d)) for p, d in zip(row, (front, front, hind, hind), strict=True)]
            for row in trace.phase
        ]
    )
    share = (warped < math.pi).mean(axis=0)
    np.testing.assert_allclose(share, [front, front, hind, hind], atol=2.0 / 500)


def test_hip_extremes_are_offset_plus_minus_amplitude_forward_at_touchdown() -> None:
    params = CpgParams(hip_offset=3.0, hip_amplitude=12.0)
    controller = make(params)
    controller.reset(initial_phases=gait_phases(controller.gait))
    trace = run_open_loop(controller, 2.0)
    hip = np.degrees(trace.hip_des)
    np.testing.assert_allclose(hip.max(axis=0), 15.0, atol=1e-3)
    np.testing.assert_allclose(hip.min(axis=0), -9.0, atol=1e-3)
    assert hip_angle(0.0, 0.1, 0.2) == pytest.approx(0.3)  # forward at touchdown (S5)
    assert hip_angle(math.pi, 0.1, 0.2) == pytest.approx(-0.1)  # back at toe-off


@pytest.mark.parametrize("lead", [0.125, 0.25])
@pytest.mark.parametrize(
    ("shift", "overswing"), [(0.1, 0.13), (-0.2, 0.0), (0.5, -0.3), (0.0, 0.5)]
)
def test_knee_flexion_starts_at_knee_shift_and_ends_by_shifted_touchdown(
    shift: float, overswing: float, lead: float
) -> None:
    beta = 12.0
    timing = KneeTiming(shift, overswing, beta, lead)
    amplitude, offset = 30.0, 5.0
    onset = math.pi * (1.0 + shift)  # S7 in the warped phase
    assert timing.onset == pytest.approx(onset)

    def knee(warped: float) -> float:
        return knee_angle(warped % TWO_PI, timing.onset, timing, amplitude, offset)

    # The sigmoids' centres lie lead·W inside the window: σ(−2β·lead) of the amplitude is
    # flexed at the onset and still flexed at 2π + δ_overSwing (5 % for 1/8, 0.25 % for 1/4).
    edge = amplitude / (1.0 + math.exp(2.0 * beta * lead))
    assert knee(onset) - offset == pytest.approx(edge, rel=0.01)
    assert knee(TWO_PI + overswing) - offset == pytest.approx(edge, rel=0.01)
    before = np.linspace(max(overswing, 0.0) + 1e-6, onset - 1e-6, 200)
    assert max(knee(w) for w in before) - offset <= edge * 1.01  # extended until the onset
    assert knee(onset + 0.1 * timing.window) - offset > 2 * edge  # flexing right after it
    middle = onset + 0.5 * timing.window
    assert knee(middle) == pytest.approx(offset + amplitude, abs=0.01 * amplitude)
    assert knee(TWO_PI + overswing - 0.1 * timing.window) - offset > 2 * edge


def test_controller_knee_flexes_only_between_knee_shift_and_shifted_touchdown() -> None:
    params = CpgParams(knee_phase_shift=0.2, overswing=0.1)
    controller = make(params)
    controller.reset(initial_phases=gait_phases(controller.gait))
    trace = run_open_loop(controller, 2.0)
    lead, beta = SETTLED.knee_lead, SETTLED.knee_transition
    timing = KneeTiming(0.2, 0.1, beta, lead)
    knee = np.degrees(trace.knee_des[:, 0])
    warped = np.array([warp_phase(p, Warp(0.56)) for p in trace.phase[:, 0]])
    edge = params.knee_amplitude / (1.0 + math.exp(2.0 * beta * lead))  # flexed at the ends
    flexing = warped[knee > params.knee_offset + 1.1 * edge]
    assert flexing.size
    assert np.all((flexing >= timing.onset) | (flexing <= 0.1))
    assert flexing[flexing >= math.pi].min() < timing.onset + 0.1 * timing.window
    assert knee.max() == pytest.approx(params.knee_offset + params.knee_amplitude, abs=0.3)


@pytest.mark.parametrize("rate", [4.0, 3.0, 2.0, 1.0])
def test_smoothing_reaches_95_percent_after_three_over_rate(rate: float) -> None:
    """S13 is integrated exactly: 95 % at ln(20)/α = 2.996/α s, just under 3/α."""
    dt = 0.002
    smoother = Smoother({"p": rate}, dt)
    smoother.set_target("p", [1.0, 2.0, -1.0, 0.5])
    ticks = 0
    while smoother.value["p"][0] < 0.95:
        smoother.step()
        ticks += 1
    assert ticks * dt == pytest.approx(math.log(20.0) / rate, abs=dt)
    assert ticks * dt <= 3.0 / rate
    np.testing.assert_allclose(
        np.array(smoother.value["p"]) / [1.0, 2.0, -1.0, 0.5], 0.95, atol=2e-3
    )


def test_smoother_settles_exactly_and_then_stops() -> None:
    smoother = Smoother({"p": 4.0}, 0.002)
    smoother.set_target("p", [1.0] * 4)
    for _ in range(5000):
        smoother.step()
    assert smoother.settled
    assert smoother.value["p"] == [1.0] * 4
    assert smoother.step() == []


def test_parameter_change_mid_run_settles_within_a_stride() -> None:
    controller = make()
    controller.reset(initial_phases=gait_phases(controller.gait))
    run_open_loop(controller, 1.0)
    controller.set_params(CpgParams(hip_amplitude=10.0))
    run_open_loop(controller, 1.0)
    trace = run_open_loop(controller, 1.0)
    np.testing.assert_allclose(np.degrees(trace.hip_des).max(axis=0), 10.0, atol=0.2)


def test_gait_change_moves_phases_to_the_new_pattern() -> None:
    controller = make()
    controller.reset(initial_phases=gait_phases(controller.gait))
    pace = registry.get("gait", "pace").factory()
    controller.set_gait(pace)
    trace = run_open_loop(controller, 12.0)
    assert np.abs(phase_lock_error(trace.phase[-1], pace.phase_differences())).max() < 1e-3


def test_starts_from_standing_still_and_ramps_up() -> None:
    params = CpgParams(hip_offset=2.0)
    controller = make(params, control=ControlConfig())
    controller.reset(0)
    np.testing.assert_allclose(np.degrees(controller.hip_des), 2.0)
    np.testing.assert_allclose(np.degrees(controller.knee_des), params.knee_offset)
    trace = run_open_loop(controller, 8.0)
    first = np.degrees(trace.hip_des[:250])  # 0.5 s: still small
    last = np.degrees(trace.hip_des[-500:])  # a whole stride at the end: full amplitude
    assert np.abs(first - 2.0).max() < 0.5 * params.hip_amplitude
    np.testing.assert_allclose(last.max(axis=0), 2.0 + params.hip_amplitude, atol=0.3)
    steps = np.diff(np.unwrap(trace.phase, axis=0), axis=0)
    assert steps[:5].mean() < 0.1 * steps[-5:].mean()  # frequency ramps from zero


def test_tick_reuses_its_arrays_and_allocates_nothing_lasting() -> None:
    controller = make(control=ControlConfig())
    controller.reset(0)
    obs = Observation()
    arrays = (
        controller.phase,
        controller.hip_des,
        controller.knee_des,
        controller.command.hip_current,
    )
    for _ in range(200):
        controller(obs)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for tick in range(2000):
        obs.contact[:] = controller.warped_phase < math.pi if tick % 7 else False
        command = controller(obs)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    growth = sum(stat.size_diff for stat in after.compare_to(before, "filename"))
    assert growth < 4096
    assert command is controller.command
    assert (
        controller.phase,
        controller.hip_des,
        controller.knee_des,
        controller.command.hip_current,
    ) == arrays


@pytest.mark.parametrize(("name", "value"), [("knee_phase_shift", 0.9), ("overswing", 1.0)])
def test_params_out_of_range(name: str, value: float) -> None:
    from morti_lab.config import RangeError

    with pytest.raises(RangeError, match=name):
        CpgParams(**{name: value})


def test_knee_window_must_leave_room_to_flex_and_extend() -> None:
    from morti_lab.config import RangeError

    with pytest.raises(RangeError, match="no room"):
        CpgParams(knee_phase_shift=-0.8, overswing=0.7)
    CpgParams(knee_phase_shift=-0.2 * math.pi, overswing=0.2 * math.pi)  # Table S6's corner


def test_paired_parameters_move_as_pairs() -> None:
    smoother = Smoother({"p": 4.0}, 0.002, paired=["p"])
    smoother.set_target("p", [1.0, 1.0, 2.0, 2.0])
    for _ in range(200):
        smoother.step()
    value = smoother.value["p"]
    assert value[0] == value[1] and value[2] == value[3]
    assert value[0] == pytest.approx(1.0 - math.exp(-4.0 * 0.4))
    with pytest.raises(ValueError, match="paired"):
        smoother.set_target("p", [1.0, 2.0, 2.0, 2.0])


@pytest.mark.parametrize(
    ("name", "low", "high"),
    [
        ("hip_offset", -45.0, 45.0),
        ("hip_amplitude", 0.0, 45.0),
        ("knee_amplitude", 0.0, 90.0),
        ("knee_offset", -10.0, 60.0),
        ("frequency", 0.05, 5.0),
        ("duty_factor_front", 0.05, 0.95),
        ("duty_factor_hind", 0.05, 0.95),
        ("hip_amplitude_front", 0.0, 45.0),
    ],
)
def test_params_accept_their_range_and_refuse_beyond(name: str, low: float, high: float) -> None:
    for value in (low, high):
        assert getattr(CpgParams(**{name: value}), name) == value
    for value in (low - 0.01, high + 0.01):
        with pytest.raises(RangeError, match=name):
            CpgParams(**{name: value})


def test_one_network_step_follows_s1_with_an_asymmetric_coupling() -> None:
    from morti_lab.cpg.network import PhaseNetwork

    coupling = np.array([[0, 2.0, 0.5, 1.0], [0.5, 0, 1.5, 0], [2.0, 1.0, 0, 0.25], [1, 0, 3, 0]])
    offsets = np.array([0.0, 0.5, 1.5, 4.0])
    phases = np.array([0.3, 1.9, 2.2, 5.0])
    omega, rate, gain, dt = np.array([6.0, 6.5, 7.0, 5.5]), np.array([1, 0.5, 1, 0.9]), 3.0, 0.002
    network = PhaseNetwork(coupling, gain)
    network.set_phase_offsets(offsets)
    network.reset(phases)
    wrapped = network.step(dt, omega.tolist(), rate.tolist())
    target = offsets[None, :] - offsets[:, None]  # Φ_jk = ψ_k − ψ_j
    drive = gain * np.sum(coupling * np.sin(phases[None, :] - phases[:, None] - target), axis=1)
    velocity = rate * (omega + drive)  # S1 with the S17 factor
    np.testing.assert_allclose(network.velocity, velocity, rtol=1e-12)
    np.testing.assert_allclose(network.phase, phases + dt * velocity, rtol=1e-12)
    assert wrapped is False and network.wrapped == [False] * 4
    network.reset([TWO_PI - 1e-4, 1.0, 1.0, 1.0])
    assert network.step(dt, omega.tolist(), [1.0] * 4) is True
    assert network.wrapped == [True, False, False, False]


def cpg_trace(tmp_path, *overrides: str):
    import pandas as pd
    from hydra import compose, initialize_config_module

    from morti_lab.app import run_task

    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", overrides=["task=cpg", "task.duration=1", *overrides])
    run_dir = tmp_path / "_".join(overrides or ["default"])
    run_task(cfg, run_dir)
    return pd.read_csv(run_dir / "cpg_trace.csv")


@pytest.mark.slow
def test_task_cpg_commands_through_the_robots_motors(tmp_path) -> None:
    """``task=cpg`` turns torques into currents with ``robot.motors``: twice the knee gear, half
    the knee current (feed-forward and PID alike); the CPG itself does not change."""
    default = cpg_trace(tmp_path)
    geared = cpg_trace(tmp_path, "robot.motors.knee_gear=24")
    knee = [f"knee_current_{leg}" for leg in ("FL", "FR", "HL", "HR")]
    assert default[knee].abs().max().max() > 0.1
    np.testing.assert_allclose(geared[knee], default[knee] / 2.0, rtol=1e-4, atol=2e-5)
    rest = [c for c in default.columns if c not in knee]
    np.testing.assert_allclose(geared[rest], default[rest])


def test_the_per_leg_parameters_are_written_once() -> None:
    """PER_LEG is the one list: CpgParams' fields and overrides, the smoothed values of both
    engines (in the kernels' row order) and the figures' labels follow it."""
    from dataclasses import fields

    from morti_lab.control.config import SMOOTHED_NAMES, InitialParams, SmoothingRates
    from morti_lab.cpg.params import PER_LEG, PER_LEG_NAMES, symbol

    assert PER_LEG_NAMES == tuple(p.name for p in PER_LEG)
    names = {f.name for f in fields(CpgParams)}
    for name in PER_LEG_NAMES:
        assert {name, f"{name}_front", f"{name}_hind"} <= names
        assert len(set(CpgParams().per_leg(name))) == 1
    assert SMOOTHED_NAMES[:len(PER_LEG)] == PER_LEG_NAMES
    for schema in (SmoothingRates, InitialParams):
        assert set(PER_LEG_NAMES) <= {f.name for f in fields(schema)}
    assert symbol("hip_offset") == "Θ_hipOffset"
    assert symbol("duty_factor_front") == "D_front"
    with pytest.raises(KeyError, match="known"):
        symbol("hip_ofset")


def test_per_leg_ranges_hold_for_every_leg_pair() -> None:
    from morti_lab.cpg.params import PER_LEG

    for parameter in PER_LEG:
        for suffix in ("", "_front", "_hind"):
            with pytest.raises(RangeError, match=parameter.name + suffix):
                CpgParams(**{parameter.name + suffix: parameter.high + 1.0})
