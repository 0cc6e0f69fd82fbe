"""The control loop as compiled code (numba) for a compiled controller. On MuJoCo one call runs
many ticks: per tick the controller's kernel, the backend's kernel (currents, ``mj_step``,
sensors) and the recorder's row, then the divergence and fall checks, in the order of the
Python loop, so that the trace is the same; with the rig's command- and observation-path
non-idealities on (a :class:`~morti_lab.backends.rig.RigBackend` around MuJoCo), the rig's
kernels run around the backend's (:func:`rig_ticks`). On PyBullet, whose physics only Python
can step, two compiled calls per tick surround the backend's ``advance``: the controller's
kernel with the backend's currents, then the backend's sensing with the recorder's row and the
checks.
:func:`compiled_runner` gives the runner of a (setup, controller) pair, or None where the
Python loop must run (another backend or controller, observers, a backend step replaced on the
instance, a FootTile with random inputs, or the rig's non-idealities around PyBullet).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit

from morti_lab import kernel_cache
from morti_lab.backends import mujoco_kernels as plant
from morti_lab.backends import pybullet_kernels as bullet
from morti_lab.backends import rig_kernels as rig
from morti_lab.backends.glue import BODY_PITCH, BODY_ROLL, BODY_X, BODY_Y, BODY_Z, TIME
from morti_lab.control import kernels as control
from morti_lab.reflexes.base import declared_kernel
from morti_lab.results.trace import PER_LEG_COLUMNS

kernel_cache.install()  # before the first @njit: the cache keyed on every kernel module

CHUNK = 1000
"""Ticks per compiled call: a time-out's signal is handled between two calls (2 s simulated)."""
RUNNING, DIVERGED, FELL = 0, 1, 2
Runner = Callable[[int], tuple[Any, int, bool, bool]]
"""``run(ticks) -> (observation, ticks run, diverged, fell)``."""


@njit(cache=True)
def fast_ticks(ticks, fall, legs, flags, counts, constants, links, glue, plant_counts, ctrl,
               qpos, qvel, actuator_force, touch, time, torque_gains, scalars, torques, force,
               pressure, contact, hip_angle, hip_velocity, knee_angle, knee_velocity,
               hip_current, knee_current, hip_enabled, data, count, activity_rows, body_rows):
    """:func:`morti_lab.rollout.loop.run_ticks`'s fast path, one MuJoCo rollout's ticks in
    compiled code: up to ``ticks`` ticks; returns (ticks run, RUNNING, DIVERGED or FELL).
    ``fall`` holds (stop at a fall: 0/1, min body height m, max |pitch| rad, max |roll| rad)."""
    for ran in range(1, ticks + 1):
        control.tick(legs, flags, counts, constants, links, contact, hip_angle, hip_velocity,
                     knee_angle, knee_velocity, hip_current, knee_current, hip_enabled)
        if plant.step(glue, plant_counts, ctrl, qpos, qvel, actuator_force, touch, time,
                      torque_gains, hip_current, knee_current, hip_enabled, scalars, torques,
                      force, pressure, contact):
            return ran, DIVERGED
        record_row(data, count, scalars, legs, flags, contact, hip_angle, knee_angle, torques,
                   activity_rows, body_rows)
        if fell(fall, scalars):
            return ran, FELL
    return ticks, RUNNING


@njit(cache=True)
def rig_ticks(ticks, fall, legs, flags, counts, constants, links, glue, plant_counts, ctrl,
              qpos, qvel, actuator_force, touch, time, torque_gains, scalars, torques, force,
              pressure, inner_contact, rig_constants, rig_counts, commands, current, gains,
              inverse_inertia, gap, rotor_speed, drive_hip, drive_knee, drive_enabled, sensed,
              held, left, draws, log, inner_hip_angle, inner_knee_angle, inner_ankle_angle,
              inner_hip_velocity, inner_knee_velocity, inner_ankle_velocity, hip_angle,
              knee_angle, ankle_angle, hip_velocity, knee_velocity, ankle_velocity, foot_pressure,
              contact, hip_current, knee_current, hip_enabled, data, count, activity_rows,
              body_rows):
    """:func:`fast_ticks` through the rig's command- and observation-path non-idealities
    (:mod:`morti_lab.backends.rig_kernels`, in :class:`morti_lab.backends.rig.RigBackend`'s
    order). The controller reads the rig's observation (``hip_angle`` .. ``contact``, the
    sensor delay line's oldest reading) and commands ``hip_current`` ..; the rig drives MuJoCo's
    step with ``drive_*`` and reads its observation (``inner_*``, ``pressure``,
    ``inner_contact``). The recorder's row is the Python loop's: the rig's joints and contacts,
    the backend's (undelayed) body and torques."""
    for ran in range(1, ticks + 1):
        control.tick(legs, flags, counts, constants, links, contact, hip_angle, hip_velocity,
                     knee_angle, knee_velocity, hip_current, knee_current, hip_enabled)
        rig.actuate(rig_constants, rig_counts, commands, current, gains, inverse_inertia, gap,
                    rotor_speed, inner_hip_velocity, inner_knee_velocity, hip_current,
                    knee_current, hip_enabled, drive_hip, drive_knee)
        diverged = plant.step(glue, plant_counts, ctrl, qpos, qvel, actuator_force, touch, time,
                              torque_gains, drive_hip, drive_knee, drive_enabled, scalars,
                              torques, force, pressure, inner_contact)
        rig_counts[rig.TICK] += 1
        if diverged:
            return ran, DIVERGED
        rig.sense(rig_constants, rig_counts, sensed, held, left, draws, log, inner_hip_angle,
                  inner_knee_angle, inner_ankle_angle, inner_hip_velocity, inner_knee_velocity,
                  inner_ankle_velocity, pressure, inner_contact)
        rig.publish(sensed, hip_angle, knee_angle, ankle_angle, hip_velocity, knee_velocity,
                    ankle_velocity, foot_pressure, contact)
        record_row(data, count, scalars, legs, flags, contact, hip_angle, knee_angle, torques,
                   activity_rows, body_rows)
        if fell(fall, scalars):
            return ran, FELL
    return ticks, RUNNING


@njit(cache=True)
def record_row(data, count, scalars, legs, flags, contact, hip_angle, knee_angle, torques,
               activity_rows, body_rows):
    """The recorder's row of this tick (the columns of :mod:`morti_lab.results.recorder`);
    ``body_rows``: the rows of a free mount's lateral position and roll (-1: not recorded)."""
    row = count[0]
    data[0, row] = scalars[TIME]
    data[1, row] = scalars[BODY_X]
    data[2, row] = scalars[BODY_Z]
    data[3, row] = scalars[BODY_PITCH]
    for leg in range(4):
        data[4 + leg, row] = legs[control.PHASE, leg]
        data[8 + leg, row] = contact[leg]
        data[12 + leg, row] = legs[control.HIP_DES, leg]
        data[16 + leg, row] = hip_angle[leg]
        data[20 + leg, row] = legs[control.KNEE_DES, leg]
        data[24 + leg, row] = knee_angle[leg]
        data[28 + leg, row] = torques[leg]
        data[32 + leg, row] = torques[4 + leg]
        for r in range(activity_rows.shape[0]):
            source = activity_rows[r]
            data[36 + 4 * r + leg, row] = flags[source, leg] if source >= 0 else 0.0
    if body_rows[0] >= 0:
        data[body_rows[0], row] = scalars[BODY_Y]
    if body_rows[1] >= 0:
        data[body_rows[1], row] = scalars[BODY_ROLL]
    count[0] = row + 1


@njit(cache=True)
def fell(fall, scalars):
    """Whether the run stops at a fall (``fall``: stop at a fall 0/1, min height, max |pitch|,
    max |roll|)."""
    return fall[0] != 0.0 and (scalars[BODY_Z] < fall[1] or abs(scalars[BODY_PITCH]) > fall[2]
                               or abs(scalars[BODY_ROLL]) > fall[3])


@njit(cache=True)
def control_and_actuate(legs, flags, counts, constants, links, contact, hip_angle, hip_velocity,
                        knee_angle, knee_velocity, hip_current, knee_current, hip_enabled,
                        actuation, currents, motor_torque):
    """The first half of a tick on a backend whose physics runs in Python: the controller's
    kernel, then the backend's currents and motor torques."""
    control.tick(legs, flags, counts, constants, links, contact, hip_angle, hip_velocity,
                 knee_angle, knee_velocity, hip_current, knee_current, hip_enabled)
    bullet.actuate(actuation, hip_current, knee_current, hip_enabled, currents, motor_torque)


@njit(cache=True)
def sense_and_record(fall, glue, plant_counts, positions, velocities, normal_force, scalars,
                     force, pressure, contact, legs, flags, hip_angle, knee_angle, torques, data,
                     count, activity_rows, body_rows):
    """The second half, after the physics: the backend's sensing, the recorder's row and the
    fall check; returns RUNNING, DIVERGED (nothing recorded) or FELL."""
    if bullet.sense(glue, plant_counts, positions, velocities, normal_force, scalars, force,
                    pressure, contact):
        return DIVERGED
    record_row(data, count, scalars, legs, flags, contact, hip_angle, knee_angle, torques,
               activity_rows, body_rows)
    return FELL if fell(fall, scalars) else RUNNING


def compiled_runner(backend: Any, controller: Any, recorder: Any, observers: Any,
                    fall: tuple[float, float] | None) -> Runner | None:
    """``run(ticks) -> (observation, ticks run, diverged, fell)`` over the compiled loop, or
    None where it does not apply (the Python loop runs instead). ``fall``: (min body height m,
    max |pitch| rad[, max |roll| rad]) of a fall that ends the run, or None."""
    kernel_glue = getattr(backend, "kernel_glue", None)
    if (observers or getattr(controller, "engine", "python") != "compiled"
            or kernel_glue is None or "step" in vars(backend)):  # a step wrapped by its caller
        return None
    glue = kernel_glue()
    if glue is None or not glue.usable():
        return None
    obs, command = backend.observation, controller.command
    names = [f"{c}_{leg}" for c in PER_LEG_COLUMNS for leg in ("FL", "FR", "HL", "HR")]
    if recorder.columns[4:4 + len(names)] != names:
        return None
    enabled = controller.reflexes
    if any(declared_kernel(reflex) not in control.REFLEX_KERNELS for reflex in enabled.values()):
        return None
    activity_rows = np.array([  # each reflex's activity row in the kernel's flags
        control.REFLEX_KERNELS[declared_kernel(enabled[name])][2] if name in enabled else -1
        for name in recorder.reflexes], dtype=np.intp)
    limits = np.zeros(4) if fall is None else np.array([1.0, *fall[:2], _roll_limit(fall)])
    body_rows = recorder.body_rows()
    state = controller.kernel_arguments()
    if glue.python_physics:
        before = (*state, obs.contact, obs.hip_angle, obs.hip_velocity, obs.knee_angle,
                  obs.knee_velocity, command.hip_current, command.knee_current,
                  command.hip_enabled, *glue.actuation)
        after = (limits, *glue.sensing, state[0], state[1], obs.hip_angle, obs.knee_angle,
                 glue.torques, recorder.data, recorder.count, activity_rows, body_rows)
        advance = glue.advance

        def chunk(ticks: int) -> tuple[int, int]:
            """One tick: two compiled calls around the backend's physics in Python."""
            control_and_actuate(*before)
            advance()
            return 1, sense_and_record(*after)
    elif isinstance(glue, rig.Glue):
        plant_glue = glue.inner
        before = (limits, *state, *plant_glue.arguments, *plant_glue.outputs, *glue.arguments,
                  *glue.drive, *glue.sensing)
        after = (*glue.readings, *glue.observation, command.hip_current, command.knee_current,
                 command.hip_enabled, recorder.data, recorder.count, activity_rows, body_rows)

        def chunk(ticks: int) -> tuple[int, int]:
            """Up to CHUNK ticks through the rig in one compiled call, the contact loss's
            random numbers drawn ahead."""
            ticks = min(CHUNK, ticks)
            glue.draw(ticks)
            try:
                return rig_ticks(ticks, *before, glue.draws, glue.log, *after)
            finally:
                glue.drawn()
    else:
        arguments = (
            limits, *state, *glue.arguments, *glue.outputs, obs.hip_angle, obs.hip_velocity,
            obs.knee_angle, obs.knee_velocity, command.hip_current, command.knee_current,
            command.hip_enabled, recorder.data, recorder.count, activity_rows, body_rows)

        def chunk(ticks: int) -> tuple[int, int]:
            """Up to CHUNK ticks in one compiled call."""
            return fast_ticks(min(CHUNK, ticks), *arguments)

    capacity = recorder.data.shape[1]

    def run(ticks: int) -> tuple[Any, int, bool, bool]:
        if len(recorder) + ticks > capacity:
            raise ValueError(f"the recorder holds {capacity} ticks: {len(recorder)} recorded, "
                             f"{ticks} more asked for")
        done, status = 0, RUNNING
        glue.start()
        try:
            while done < ticks and status == RUNNING:
                ran, status = chunk(ticks - done)
                done += ran
        finally:
            glue.finish(status == DIVERGED)
        return obs, done, status == DIVERGED, status == FELL

    return run


def _roll_limit(fall: tuple[float, ...]) -> float:
    """The |roll| (rad) of a fall: a free mount's third limit, none on a rail."""
    return fall[2] if len(fall) > 2 else np.inf
