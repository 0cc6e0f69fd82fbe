"""The compiled control tick (numba): reflexes, S13 smoothing, the network (S1-S2), warping and
trajectories (S3-S12) and both PID loops (S14-S15) for the four legs, in one call per tick.

The state lives in a few preallocated arrays (rows named by the constants below) owned by
:class:`morti_lab.control.compiled.CompiledController`. Every step does the same float operations
in the same order as the readable reference (:mod:`morti_lab.control.controller` and the modules
it uses), so both engines produce the same numbers.
"""

from __future__ import annotations

import math

from numba import njit

from morti_lab import kernel_cache
from morti_lab.control.config import SMOOTHED_NAMES

kernel_cache.install()  # before the first @njit: the cache keyed on every kernel module

TWO_PI = 2.0 * math.pi
PI = math.pi

# Rows of the per-leg float state ``legs`` (rows x 4).
PHASE = 0  # φ (S1-S2), rad in [0, 2π)
WARPED = 1  # ϕ (S3), rad
HIP_DES = 2  # Θ_hip,des (S5), rad
KNEE_DES = 3  # Θ_knee,des (S6) plus reflex flexion, rad
VELOCITY = 4  # φ̇ of the last step, rad/s
RATE = 5  # the reflexes' factor on φ̇ (S16-S17)
KNEE_EXTRA = 6  # rad of reflex knee flexion
KNEE_ONSET = 7  # re-timed knee flexion onset (inf: the nominal)
TOUCHDOWN_START = 8
TOUCHDOWN_END = 9
TOE_OFF_START = 10
TOE_OFF_END = 11
KNEE_SHIFT = 12  # δ_φ,knee
HIP_PREVIOUS = 13  # PID: the previous target
HIP_INTEGRAL = 14
KNEE_PREVIOUS = 15
KNEE_INTEGRAL = 16
STANCE_END = 17  # warp S3: 2πD
STANCE_GAIN = 18  # 1/(2D)
SWING_GAIN = 19  # 1/(2(1 − D))
SWING_SHIFT = 20  # 2π(1 − 2D)
TIMING_ONSET = 21  # knee timing: φ_kneeShift
TIME_CONSTANT = 22  # T = W/(2β)
LEAD = 23  # λ·W
EXTENSION_CENTRE = 24  # touchdown − λ·W
LTD_RATE = 25  # δ_decay^b of the late touchdown
LTO_RATE = 26  # δ_decay^b of the late toe-off
SMOOTHED = 27  # first row of the smoothed values (one row per parameter), then the targets

# Smoothed parameters: rows SMOOTHED + p (value) and SMOOTHED + N_SMOOTHED + p (target), p the
# index in control.config.SMOOTHED_NAMES. Literals, as numba freezes them into the cached
# kernels (whose cache sees this file only): _check_smoothed_rows() holds them to that list.
HIP_OFFSET, HIP_AMPLITUDE, KNEE_AMPLITUDE, KNEE_OFFSET = 0, 1, 2, 3
KNEE_PHASE_SHIFT, OVERSWING, DUTY_FACTOR, OMEGA, PHASE_OFFSET = 4, 5, 6, 7, 8
N_SMOOTHED = 9
LEG_ROWS = SMOOTHED + 2 * N_SMOOTHED

# Rows of the per-leg flags ``flags`` (rows x 4).
CONTACT = 0
HIP_ENABLED = 1
LTD_ON, ETD_ON, ETO_ON, LTO_ON = 2, 3, 4, 5  # the reflexes' activity
LTD_TOUCHED = 6
LTO_LIFTED = 7
ETD_DOWN = 8
ETD_LIFTED = 9
ETO_DOWN = 10
ETO_RETIMED = 11
FLAG_ROWS = 12

# Entries of the integer state ``counts``: ticks since reset, then per smoothed parameter the
# ticks its transition has left (−1: settled).
TICKS = 0
LEFT = 1
COUNT_ENTRIES = LEFT + N_SMOOTHED

# Entries of the constants ``constants``: the first N_SMOOTHED are the smoothing gains.
DT = N_SMOOTHED
INV_DT = DT + 1
BETA = DT + 2
LEAD_SHARE = DT + 3
HIP_KP, HIP_KI, HIP_KD, HIP_LIMIT, HIP_HIGH, HIP_LOW, HIP_FEEDFORWARD = range(DT + 4, DT + 11)
KNEE_KP, KNEE_KI, KNEE_KD, KNEE_LIMIT, KNEE_HIGH, KNEE_LOW, KNEE_FEEDFORWARD = range(
    DT + 11, DT + 18)
USE_LTD, LTD_DECAY, LTD_MARGIN = DT + 18, DT + 19, DT + 20
USE_ETD, ETD_EXTRA, ETD_DISABLE_HIP, ETD_MARGIN, ETD_SHARE = range(DT + 21, DT + 26)
USE_ETO, ETO_RETIME, ETO_MARGIN, ETO_EARLIEST = range(DT + 26, DT + 30)
USE_LTO, LTO_DECELERATE, LTO_DECAY, LTO_MARGIN = range(DT + 30, DT + 34)
CONSTANTS = DT + 34

REFLEX_KERNELS = {
    # kernel: (its switch in ``constants``, how many of its constants follow the switch, the
    # row of its activity in ``flags``)
    "late_touchdown": (USE_LTD, 2, LTD_ON),
    "early_touchdown": (USE_ETD, 4, ETD_ON),
    "early_toe_off": (USE_ETO, 3, ETO_ON),
    "late_toe_off": (USE_LTO, 3, LTO_ON),
}
"""The reflex kernels that :func:`tick` runs, by function name. A reflex names its kernel
(:attr:`morti_lab.reflexes.base.Reflex.kernel`) and gives its constants
(:meth:`~morti_lab.reflexes.base.Reflex.kernel_constants`); the controller writes 1 into the
switch and those constants after it."""

# Columns of a network link (``links``, one row per coupled pair j < k).
LINK_J, LINK_K, GAIN_J, GAIN_K, DIFFERENCE = 0, 1, 2, 3, 4


def _check_smoothed_rows() -> None:
    """Each smoothed parameter's row constant (its name in capitals) is its index in
    SMOOTHED_NAMES, and N_SMOOTHED their number: a list and rows out of step fail at import."""
    rows = {name: globals().get(name.upper()) for name in SMOOTHED_NAMES}
    if list(rows.values()) != list(range(N_SMOOTHED)):
        raise ImportError(f"morti_lab.control.kernels: the smoothed rows {rows} (N_SMOOTHED = "
                          f"{N_SMOOTHED}) do not follow control.config.SMOOTHED_NAMES")


_check_smoothed_rows()


@njit(cache=True)
def apply_duty_factor(legs):
    """Warp constants S3 of both leg pairs from the smoothed duty factors."""
    for first in (0, 2):
        duty_factor = legs[SMOOTHED + DUTY_FACTOR, first]
        stance_end = TWO_PI * duty_factor
        stance_gain = 0.5 / duty_factor
        swing_gain = 0.5 / (1.0 - duty_factor)
        swing_shift = TWO_PI * (1.0 - 2.0 * duty_factor)
        for leg in (first, first + 1):
            legs[STANCE_END, leg] = stance_end
            legs[STANCE_GAIN, leg] = stance_gain
            legs[SWING_GAIN, leg] = swing_gain
            legs[SWING_SHIFT, leg] = swing_shift


@njit(cache=True)
def apply_knee_timing(legs, constants):
    """Knee timing (S7-S12) and the reflexes' desired windows of both leg pairs."""
    beta, lead_share = constants[BETA], constants[LEAD_SHARE]
    for first in (0, 2):
        shift = legs[SMOOTHED + KNEE_PHASE_SHIFT, first]
        overswing = legs[SMOOTHED + OVERSWING, first]
        onset = PI + shift * PI
        touchdown = TWO_PI + overswing
        window = touchdown - onset
        time_constant = window / (2.0 * beta)
        lead = lead_share * window
        extension_centre = touchdown - lead
        if overswing > 0.0:
            start, end = TWO_PI, overswing
        else:
            start, end = TWO_PI + overswing, 0.0
        early = onset if onset <= PI else PI
        late = onset if onset >= PI else PI
        for leg in (first, first + 1):
            legs[TIMING_ONSET, leg] = onset
            legs[TIME_CONSTANT, leg] = time_constant
            legs[LEAD, leg] = lead
            legs[EXTENSION_CENTRE, leg] = extension_centre
            legs[KNEE_SHIFT, leg] = shift
            legs[TOUCHDOWN_START, leg] = start
            legs[TOUCHDOWN_END, leg] = end
            legs[TOE_OFF_START, leg] = early
            legs[TOE_OFF_END, leg] = late


@njit(cache=True)
def apply_phase_offsets(legs, links):
    """Φ_jk = ψ_k − ψ_j of every link from the smoothed offsets ψ."""
    for link in range(links.shape[0]):
        j, k = int(links[link, LINK_J]), int(links[link, LINK_K])
        links[link, DIFFERENCE] = (legs[SMOOTHED + PHASE_OFFSET, k]
                                   - legs[SMOOTHED + PHASE_OFFSET, j])


@njit(cache=True)
def apply_all(legs, links, constants):
    """Everything that depends on the smoothed parameters (at a reset)."""
    apply_duty_factor(legs)
    apply_knee_timing(legs, constants)
    apply_phase_offsets(legs, links)


@njit(cache=True)
def new_cycle(legs, flags, leg):
    """Leg ``leg`` passed 2π: the reflex outputs and memories of the last cycle end."""
    legs[KNEE_EXTRA, leg] = 0.0
    flags[HIP_ENABLED, leg] = True
    legs[KNEE_ONSET, leg] = math.inf
    legs[LTD_RATE, leg] = 1.0
    legs[LTO_RATE, leg] = 1.0
    for row in range(LTD_ON, FLAG_ROWS):
        flags[row, leg] = False


@njit(cache=True)
def trajectories(legs, flags, hip_enabled_out):
    """Warped phases (S3), hip (S5) and knee (S6) targets of every leg."""
    for leg in range(4):
        phase = legs[PHASE, leg]
        if phase < legs[STANCE_END, leg]:
            warped = phase * legs[STANCE_GAIN, leg]
        else:
            warped = (phase + legs[SWING_SHIFT, leg]) * legs[SWING_GAIN, leg]
        legs[WARPED, leg] = warped
        onset = legs[KNEE_ONSET, leg]
        if onset > legs[TIMING_ONSET, leg]:
            onset = legs[TIMING_ONSET, leg]
        legs[HIP_DES, leg] = (legs[SMOOTHED + HIP_OFFSET, leg]
                              + legs[SMOOTHED + HIP_AMPLITUDE, leg] * math.cos(warped))
        x = warped if warped >= onset else warped + TWO_PI
        tau = legs[TIME_CONSTANT, leg]
        flex = (onset + legs[LEAD, leg] - x) / tau
        extend = (legs[EXTENSION_CENTRE, leg] - x) / tau
        flex = 1.0 / (1.0 + math.exp(flex)) if flex < 700.0 else 0.0
        extend = 1.0 / (1.0 + math.exp(extend)) if extend < 700.0 else 0.0
        knee = ((flex - extend) * legs[SMOOTHED + KNEE_AMPLITUDE, leg]
                + legs[SMOOTHED + KNEE_OFFSET, leg])
        legs[KNEE_DES, leg] = knee + legs[KNEE_EXTRA, leg]
        hip_enabled_out[leg] = flags[HIP_ENABLED, leg]


@njit(cache=True)
def _slow_phase(legs, leg, row, decay):
    """One more tick of S17's deceleration in rate row ``row`` (cut to 0 below 1e-12)."""
    rate = legs[row, leg]
    rate = rate * decay if rate > 1e-12 else 0.0
    legs[row, leg] = rate
    legs[RATE, leg] *= rate


@njit(cache=True)
def _stop_slowing(legs, flags, leg, on, row):
    """A decelerating reflex that was active ends: flag ``on`` off, rate row ``row`` back to 1."""
    if flags[on, leg]:
        flags[on, leg] = False
        legs[row, leg] = 1.0


@njit(cache=True)
def late_touchdown(legs, flags, constants):
    margin, decay = constants[LTD_MARGIN], constants[LTD_DECAY]
    for leg in range(4):
        if flags[CONTACT, leg]:
            flags[LTD_TOUCHED, leg] = True
        elif (not flags[LTD_TOUCHED, leg]
              and legs[TOUCHDOWN_END, leg] + margin <= legs[WARPED, leg] < PI):
            _slow_phase(legs, leg, LTD_RATE, decay)
            flags[LTD_ON, leg] = True
            continue
        _stop_slowing(legs, flags, leg, LTD_ON, LTD_RATE)


@njit(cache=True)
def early_touchdown(legs, flags, constants):
    margin, share = constants[ETD_MARGIN], constants[ETD_SHARE]
    for leg in range(4):
        if flags[ETD_ON, leg]:
            continue
        phase = legs[WARPED, leg]
        if flags[CONTACT, leg]:
            if not flags[ETD_LIFTED, leg]:
                flags[ETD_DOWN, leg] = True
                continue
        elif phase >= PI:
            flags[ETD_LIFTED, leg] = flags[ETD_DOWN, leg]
            continue
        else:
            continue
        onset = PI * (1.0 + legs[KNEE_SHIFT, leg])
        start = legs[TOUCHDOWN_START, leg]
        touchdown = start + legs[TOUCHDOWN_END, leg]
        opens = onset + share * (touchdown - onset)
        if (opens if opens > PI else PI) <= phase < start - margin:
            flags[ETD_ON, leg] = True
            legs[KNEE_EXTRA, leg] = constants[ETD_EXTRA]
            if constants[ETD_DISABLE_HIP] != 0.0:
                flags[HIP_ENABLED, leg] = False


@njit(cache=True)
def early_toe_off(legs, flags, constants):
    margin, earliest = constants[ETO_MARGIN], constants[ETO_EARLIEST]
    for leg in range(4):
        phase = legs[WARPED, leg]
        if phase < legs[TOE_OFF_START, leg] - margin:
            if flags[CONTACT, leg]:
                flags[ETO_DOWN, leg] = True
            elif flags[ETO_DOWN, leg] and phase >= earliest:
                if not flags[ETO_ON, leg]:
                    flags[ETO_ON, leg] = True
                    if constants[ETO_RETIME] != 0.0 and not flags[ETO_RETIMED, leg]:
                        flags[ETO_RETIMED, leg] = True
                        shift = legs[KNEE_SHIFT, leg]
                        onset = phase + (shift if shift > 0.0 else 0.0) * (TWO_PI - phase)
                        low = legs[TOUCHDOWN_END, leg]
                        onset = max(onset, phase, low)
                        high = legs[TOE_OFF_END, leg]
                        legs[KNEE_ONSET, leg] = onset if onset < high else high
                continue
        if flags[ETO_ON, leg]:
            flags[ETO_ON, leg] = False


@njit(cache=True)
def late_toe_off(legs, flags, constants):
    margin, decay = constants[LTO_MARGIN], constants[LTO_DECAY]
    decelerate = constants[LTO_DECELERATE] != 0.0
    for leg in range(4):
        phase = legs[WARPED, leg]
        if phase >= PI:
            if not flags[CONTACT, leg]:
                flags[LTO_LIFTED, leg] = True
            elif not flags[LTO_LIFTED, leg] and phase >= legs[TOE_OFF_END, leg] + margin:
                if decelerate:
                    _slow_phase(legs, leg, LTO_RATE, decay)
                flags[LTO_ON, leg] = True
                continue
        _stop_slowing(legs, flags, leg, LTO_ON, LTO_RATE)


@njit(cache=True)
def smooth(legs, counts, constants, links):
    """One period of S13 for every moving parameter, then what depends on those that moved."""
    duty, knee, offsets = False, False, False
    for p in range(N_SMOOTHED):
        if counts[LEFT + p] < 0:
            continue
        gain, value, target = constants[p], SMOOTHED + p, SMOOTHED + N_SMOOTHED + p
        if p != PHASE_OFFSET:  # paired: FL = FR, HL = HR
            legs[value, 0] = legs[value, 1] = legs[value, 0] + gain * (
                legs[target, 0] - legs[value, 0])
            legs[value, 2] = legs[value, 3] = legs[value, 2] + gain * (
                legs[target, 2] - legs[value, 2])
        else:
            for leg in range(4):
                legs[value, leg] += gain * (legs[target, leg] - legs[value, leg])
        counts[LEFT + p] -= 1
        if counts[LEFT + p] <= 0:
            for leg in range(4):
                legs[value, leg] = legs[target, leg]
            counts[LEFT + p] = -1
        if p == DUTY_FACTOR:
            duty = True
        elif p == KNEE_PHASE_SHIFT or p == OVERSWING:
            knee = True
        elif p == PHASE_OFFSET:
            offsets = True
    if duty:
        apply_duty_factor(legs)
    if knee:
        apply_knee_timing(legs, constants)
    if offsets:
        apply_phase_offsets(legs, links)


@njit(cache=True)
def network(legs, flags, links, dt):
    """Explicit Euler step of the coupled oscillators (S1-S2) with the reflexes' rates."""
    for leg in range(4):
        legs[VELOCITY, leg] = legs[SMOOTHED + OMEGA, leg]
    for link in range(links.shape[0]):
        j, k = int(links[link, LINK_J]), int(links[link, LINK_K])
        s = math.sin(legs[PHASE, k] - legs[PHASE, j] - links[link, DIFFERENCE])
        legs[VELOCITY, j] += links[link, GAIN_J] * s
        legs[VELOCITY, k] -= links[link, GAIN_K] * s
    for leg in range(4):
        velocity = legs[VELOCITY, leg] * legs[RATE, leg]
        legs[VELOCITY, leg] = velocity
        value = legs[PHASE, leg] + dt * velocity
        if value >= TWO_PI:
            value -= TWO_PI
            legs[PHASE, leg] = value
            new_cycle(legs, flags, leg)
        else:
            if value < 0.0:
                value += TWO_PI
            legs[PHASE, leg] = value


@njit(cache=True)
def pid(legs, constants, row, first, desired_row, angle, velocity, out, flags, gated):
    """S14/S15 for the four legs: gains at ``constants[first:]``, the previous target and the
    integral in rows ``row``, ``row + 1``; a disabled leg (``gated``) gets 0 A."""
    kp, ki, kd = constants[first], constants[first + 1], constants[first + 2]
    limit, high, low = constants[first + 3], constants[first + 4], constants[first + 5]
    feedforward, dt, inv_dt = constants[first + 6], constants[DT], constants[INV_DT]
    for leg in range(4):
        target = legs[desired_row, leg]
        rate = (target - legs[row, leg]) * inv_dt
        legs[row, leg] = target
        if gated and not flags[HIP_ENABLED, leg]:
            out[leg] = 0.0
            continue
        measured = angle[leg]
        error = target - measured
        total = legs[row + 1, leg] + error * dt
        total = limit if total > limit else -limit if total < -limit else total
        legs[row + 1, leg] = total
        current = kp * error + kd * (rate - velocity[leg]) + ki * total + feedforward * measured
        out[leg] = high if current > high else low if current < low else current


@njit(cache=True)
def tick(legs, flags, counts, constants, links, contact, hip_angle, hip_velocity, knee_angle,
         knee_velocity, hip_current, knee_current, hip_enabled):
    """One control period: reflexes → S13 → network → trajectories → PID (the Controller's
    ``__call__``); writes the command arrays."""
    for leg in range(4):
        flags[CONTACT, leg] = contact[leg]
        legs[RATE, leg] = 1.0
    if constants[USE_LTD] != 0.0:
        late_touchdown(legs, flags, constants)
    if constants[USE_ETD] != 0.0:
        early_touchdown(legs, flags, constants)
    if constants[USE_ETO] != 0.0:
        early_toe_off(legs, flags, constants)
    if constants[USE_LTO] != 0.0:
        late_toe_off(legs, flags, constants)
    smooth(legs, counts, constants, links)
    network(legs, flags, links, constants[DT])
    counts[TICKS] += 1
    trajectories(legs, flags, hip_enabled)
    pid(legs, constants, HIP_PREVIOUS, HIP_KP, HIP_DES, hip_angle, hip_velocity, hip_current,
        flags, True)
    pid(legs, constants, KNEE_PREVIOUS, KNEE_KP, KNEE_DES, knee_angle, knee_velocity,
        knee_current, flags, False)
