"""The rig's command- and observation-path non-idealities as compiled code (numba), the
operations of :class:`morti_lab.backends.rig.RigBackend` in its order, on its own arrays:
:func:`actuate` before the wrapped backend's step (the actuation latency, the current loop and
the backlash), :func:`sense` and :func:`publish` after it (the sensor latency and the contact
loss). :class:`Glue` gathers the arrays of one RigBackend around a MuJoCo backend's glue; the
compiled loop (:func:`morti_lab.rollout.compiled.rig_ticks`) calls the three once per tick.

The contact loss draws its random numbers in Python, before each compiled call, from the loss's
own Generator in its order (``rng.random(4)`` per contact sample is the same stream as one
``rng.random(4 * n)``), and the Generator is left where the Python step would have left it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from morti_lab import kernel_cache

kernel_cache.install()  # before the first @njit: the cache keyed on every kernel module

# Entries of the rig's float constants ``constants``.
CURRENT_STEP, HALF_PLAY, DT, LOSS_PROBABILITY = range(4)
# Entries of the rig's integer state ``counts``.
TICK, SAMPLE_EVERY, LOSS_ON, HOLD, SAMPLE_INDEX, DRAWN, STARTED, LOGGED = range(8)
COUNTS = 8
READINGS = ("hip_angle", "knee_angle", "ankle_angle", "hip_velocity", "knee_velocity",
            "ankle_velocity", "foot_pressure", "contact")
"""The rows of a reading in the sensor delay line, the order of the kernels below (the
reference's :data:`morti_lab.backends.rig.SENSED`, checked by :class:`Glue`)."""
CONTACT = 7
"""The row of the contacts in a reading (:data:`READINGS`' last)."""


@njit(cache=True)
def actuate(constants, counts, commands, current, gains, inverse_inertia, gap, rotor_speed,
            joint_hip_velocity, joint_knee_velocity, hip_current, knee_current, hip_enabled,
            drive_hip, drive_knee):
    """The controller's command into the actuation delay line; the drivers' currents
    (``drive_hip``, ``drive_knee``) of the oldest one through the current loop and the
    backlash (``joint_*_velocity``: the wrapped backend's, undelayed)."""
    for slot in range(commands.shape[0] - 1):  # oldest first
        for row in range(3):
            for leg in range(4):
                commands[slot, row, leg] = commands[slot + 1, row, leg]
    newest = commands.shape[0] - 1
    for leg in range(4):
        commands[newest, 0, leg] = hip_current[leg]
        commands[newest, 1, leg] = knee_current[leg]
        commands[newest, 2, leg] = 1.0 if hip_enabled[leg] else 0.0
    step = constants[CURRENT_STEP]
    for leg in range(4):
        current[leg] += (commands[0, 0, leg] * commands[0, 2, leg] - current[leg]) * step
        current[4 + leg] += (commands[0, 1, leg] - current[4 + leg]) * step
    half = constants[HALF_PLAY]
    if half > 0:
        dt = constants[DT]
        for j in range(8):
            speed = joint_hip_velocity[j] if j < 4 else joint_knee_velocity[j - 4]
            torque = current[j] * gains[j]
            engaged = (gap[j] >= half and torque > 0) or (gap[j] <= -half and torque < 0)
            if engaged:
                rotor_speed[j] = speed
            else:
                rotor_speed[j] += torque * inverse_inertia[j] * dt
                gap[j] += (rotor_speed[j] - speed) * dt
            gap[j] = min(max(gap[j], -half), half)
            drive = current[j] if engaged else 0.0
            if j < 4:
                drive_hip[j] = drive
            else:
                drive_knee[j - 4] = drive
    else:
        for leg in range(4):
            drive_hip[leg] = current[leg]
            drive_knee[leg] = current[4 + leg]


@njit(cache=True)
def sense(constants, counts, sensed, held, left, draws, log, hip_angle, knee_angle, ankle_angle,
          hip_velocity, knee_velocity, ankle_velocity, foot_pressure, contact):
    """After a step that did not diverge: the sensor delay line one reading on, the wrapped
    backend's reading (the arrays, :data:`READINGS`' order) its newest, the contact loss on a
    contact sample (``held``: the contacts between two samples; ``left``: each foot's samples
    of loss left; ``draws``: this call's random numbers; ``log``: (sample, lost feet) rows)."""
    for slot in range(sensed.shape[0] - 1):
        for row in range(sensed.shape[1]):
            for leg in range(4):
                sensed[slot, row, leg] = sensed[slot + 1, row, leg]
    newest = sensed.shape[0] - 1
    for leg in range(4):
        sensed[newest, 0, leg] = hip_angle[leg]
        sensed[newest, 1, leg] = knee_angle[leg]
        sensed[newest, 2, leg] = ankle_angle[leg]
        sensed[newest, 3, leg] = hip_velocity[leg]
        sensed[newest, 4, leg] = knee_velocity[leg]
        sensed[newest, 5, leg] = ankle_velocity[leg]
        sensed[newest, 6, leg] = foot_pressure[leg]
        sensed[newest, CONTACT, leg] = 1.0 if contact[leg] else 0.0
    if counts[LOSS_ON]:
        if counts[TICK] % counts[SAMPLE_EVERY] == 0:
            for leg in range(4):
                held[leg] = contact[leg]
            lose(constants, counts, held, left, draws, log)
        for leg in range(4):
            sensed[newest, CONTACT, leg] = 1.0 if held[leg] else 0.0


@njit(cache=True)
def lose(constants, counts, held, left, draws, log):
    """:meth:`morti_lab.backends.foottile.ContactFaults.apply` of the rig's contact loss (mode
    "missed", no time window) on this sample's contacts ``held``, in place."""
    index = counts[SAMPLE_INDEX]
    counts[SAMPLE_INDEX] = index + 1
    first = counts[DRAWN]
    counts[DRAWN] = first + 4
    hold, probability = counts[HOLD], constants[LOSS_PROBABILITY]
    lost = 0
    for leg in range(4):
        faulty = draws[first + leg] < probability
        if hold > 1:
            if faulty and left[leg] == 0:
                left[leg] = hold
                counts[STARTED] += 1
            faulty = left[leg] > 0
            if faulty:
                left[leg] -= 1
        elif faulty:
            counts[STARTED] += 1
        if faulty:
            held[leg] = False
            lost += 1
    if lost:
        row = counts[LOGGED]
        log[row, 0], log[row, 1] = index, lost
        counts[LOGGED] = row + 1


@njit(cache=True)
def publish(sensed, hip_angle, knee_angle, ankle_angle, hip_velocity, knee_velocity,
            ankle_velocity, foot_pressure, contact):
    """The controller's observation arrays: the sensor delay line's oldest reading."""
    for leg in range(4):
        hip_angle[leg] = sensed[0, 0, leg]
        knee_angle[leg] = sensed[0, 1, leg]
        ankle_angle[leg] = sensed[0, 2, leg]
        hip_velocity[leg] = sensed[0, 3, leg]
        knee_velocity[leg] = sensed[0, 4, leg]
        ankle_velocity[leg] = sensed[0, 5, leg]
        foot_pressure[leg] = sensed[0, 6, leg]
        contact[leg] = sensed[0, CONTACT, leg] != 0.0


class Glue:
    """The arrays of one :class:`~morti_lab.backends.rig.RigBackend` that the rig's kernels
    work on, around the wrapped backend's glue ``inner`` (whose ``arguments`` and ``outputs``
    the compiled loop passes on). :meth:`start` and :meth:`finish` hand the rig's tick and its
    contact loss's state over before and after a compiled run, as the inner glue's do;
    :meth:`draw` and :meth:`drawn` surround each compiled call."""

    python_physics = False

    def __init__(self, rig: Any, inner: Any, sensed: tuple[str, ...],
                 scalars: tuple[str, ...]) -> None:
        """``sensed``, ``scalars``: the reference's delay-line rows and passed-on scalars."""
        if sensed != READINGS:
            raise RuntimeError(f"the rig senses {sensed}, its kernels {READINGS}")
        self.rig, self.inner, self.scalars = rig, inner, scalars
        backlash, loss = rig._backlash, rig.loss
        self.counts = np.zeros(COUNTS, dtype=np.intp)
        self.counts[SAMPLE_EVERY] = rig._sample_every
        self.counts[LOSS_ON] = loss is not None
        self.counts[HOLD] = 1 if loss is None else loss.hold
        self.constants = np.array([rig._current_step, backlash.half, backlash.dt,
                                   0.0 if loss is None else loss.probability])
        self._left = np.zeros(4, dtype=np.intp) if loss is None else loss._left
        self._state: Any = None
        self.draws = np.zeros(0)
        """This compiled call's random numbers of the contact loss (:meth:`draw`)."""
        self.log = np.zeros((0, 2), dtype=np.intp)
        """This compiled call's (sample index, lost feet) of each sample with a loss."""
        inner, obs, out = rig.backend.observation, rig.observation, rig._out
        self.arguments = (self.constants, self.counts, rig._commands, rig._current,
                          backlash.gains, backlash._inverse_inertia, backlash.gap,
                          backlash.rotor_speed)
        """What :func:`actuate` takes first."""
        self.drive = (out.hip_current, out.knee_current, out.hip_enabled)
        """The wrapped backend's command: the drivers' currents, the hips always enabled."""
        self.sensing = (rig._sensed, rig._contact, self._left)
        """The sensor delay line, the contacts held between samples, each foot's samples of
        loss left (:func:`sense`)."""
        self.readings = tuple(getattr(inner, name) for name in READINGS[:6])
        """The wrapped backend's joint readings (its pressures and contacts are its glue's)."""
        self.observation = tuple(getattr(obs, name) for name in READINGS)
        """The controller's observation arrays (:func:`publish`)."""

    def usable(self) -> bool:
        """Whether the wrapped backend's glue is, and the contact loss is the one the kernels
        follow (``ContactFaults`` of mode "missed" without a time window)."""
        loss = self.rig.loss
        return self.inner.usable() and (loss is None or (
            loss.mode == "missed" and loss.start_s <= 0.0 and loss.end_s == np.inf))

    def draw(self, ticks: int) -> None:
        """The random numbers of the contact samples of up to ``ticks`` ticks, drawn ahead from
        the contact loss's Generator (put back by :meth:`drawn`)."""
        loss = self.rig.loss
        if loss is None:
            return
        samples = ticks // self.rig._sample_every + 1  # at most, whatever the first tick
        self._state = loss._rng.bit_generator.state
        self.draws = loss._rng.random(4 * samples)
        if self.log.shape[0] < samples:
            self.log = np.zeros((samples, 2), dtype=np.intp)
        self.counts[DRAWN] = self.counts[LOGGED] = 0

    def drawn(self) -> None:
        """The Generator where the samples run left it; their losses into the loss's log."""
        loss = self.rig.loss
        if loss is None or self._state is None:
            return
        loss._rng.bit_generator.state = self._state
        self._state = None
        loss._rng.random(int(self.counts[DRAWN]))
        loss.log.extend((int(i), int(n)) for i, n in self.log[:self.counts[LOGGED]])

    def start(self) -> None:
        self.inner.start()
        self.counts[TICK] = self.rig._tick
        loss = self.rig.loss
        if loss is not None:
            self.counts[SAMPLE_INDEX], self.counts[STARTED] = loss._index, loss.started

    def finish(self, diverged: bool) -> None:
        self.inner.finish(diverged)
        rig = self.rig
        rig._tick = int(self.counts[TICK])
        loss = rig.loss
        if loss is not None:
            loss._index, loss.started = int(self.counts[SAMPLE_INDEX]), int(self.counts[STARTED])
        inner, obs = rig.backend.observation, rig.observation
        for name in self.scalars:
            setattr(obs, name, getattr(inner, name))

