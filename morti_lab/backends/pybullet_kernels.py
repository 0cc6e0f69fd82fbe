"""The PyBullet backend's step around its physics as compiled code (numba). Bullet is stepped
through its Python API, so a compiled loop calls Python once per tick for the physics (the
passive torques, ``stepSimulation``, the joint states and the floor's contact forces:
:meth:`~morti_lab.backends.pybullet.PybulletBackend.advance`) and compiles the rest of
:meth:`~morti_lab.backends.pybullet.PybulletBackend.step`: :func:`actuate` before it (motor
currents and torques), :func:`sense` after it (divergence, the observation's scalars, the
FootTile lag and sample), the same operations in the same order.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from morti_lab import kernel_cache
from morti_lab.backends.glue import (
    BODY_PITCH,
    BODY_PITCH_RATE,
    BODY_ROLL,
    BODY_X,
    BODY_Y,
    BODY_Z,
    MAX_SPEED_SQ,
    TIME,
    KernelGlue,
    foot_tile,
    glue_constants,
    lateral_and_roll,
)

kernel_cache.install()  # before the first @njit: the cache keyed on every kernel module

TIMESTEP = 0
"""The entry of the float constants ``glue`` that is PyBullet's own (the rest: glue.py)."""
# Entries of the float constants ``actuation``.
HIP_LIMIT, KNEE_LIMIT, HIP_GAIN, KNEE_GAIN, KNEE_FLOOR = range(5)
# Entries of the integer state ``counts``.
SUBSTEPS, CONTACT_EVERY, LATERAL, ROLL, TICK = range(5)


@njit(cache=True)
def actuate(actuation, hip_current, knee_current, hip_enabled, currents, motor_torque):
    """The commanded currents, limited (hip ±limit and off where disabled, knee [floor, limit]:
    Morti's cable cannot push, floor 0; a file robot's knee, floor -limit), into ``currents``
    (hips, knees) and the joint torques k_t·gear·I into ``motor_torque``."""
    hip_limit, knee_limit = actuation[HIP_LIMIT], actuation[KNEE_LIMIT]
    for leg in range(4):
        hip = max(min(hip_current[leg], hip_limit), -hip_limit) * hip_enabled[leg]
        knee = max(min(knee_current[leg], knee_limit), actuation[KNEE_FLOOR])
        currents[leg] = hip
        currents[4 + leg] = knee
        motor_torque[leg] = hip * actuation[HIP_GAIN]
        motor_torque[4 + leg] = knee * actuation[KNEE_GAIN]


@njit(cache=True)
def sense(glue, counts, positions, velocities, normal_force, scalars, force, pressure, contact):
    """After the physics of a tick: returns whether it diverged (a speed above the limit or a
    non-finite position); else the observation's scalars, the FootTile lag towards the floor's
    ``normal_force`` and, every ``contact_every`` ticks, the pressures and contacts."""
    tick = counts[TICK] + 1
    counts[TICK] = tick
    speed, total = 0.0, 0.0
    for dof in range(velocities.shape[0]):
        speed += velocities[dof] * velocities[dof]
        total += positions[dof]
    if not speed < glue[MAX_SPEED_SQ] or not math.isfinite(total):
        return True
    scalars[TIME] = (tick * counts[SUBSTEPS]) * glue[TIMESTEP]
    scalars[BODY_X], scalars[BODY_Z], scalars[BODY_PITCH] = positions[0], positions[1], positions[2]
    scalars[BODY_PITCH_RATE] = velocities[2]
    if counts[LATERAL] >= 0:
        scalars[BODY_Y] = positions[counts[LATERAL]]
    if counts[ROLL] >= 0:
        scalars[BODY_ROLL] = positions[counts[ROLL]]
    foot_tile(glue, tick, counts[CONTACT_EVERY], normal_force, force, pressure, contact)
    return False


class Glue(KernelGlue):
    """The arrays of one :class:`~morti_lab.backends.pybullet.PybulletBackend` that
    :func:`actuate` and :func:`sense` work on, and its Python part of a tick (``advance``)."""

    python_physics = True

    def __init__(self, backend: Any) -> None:
        tile, obs = backend._foot_tile, backend.observation
        super().__init__(backend, np.array([backend.options.control_substeps,
                                            backend._contact_every, *lateral_and_roll(backend),
                                            0], dtype=np.intp), TICK)
        self.glue = glue_constants(backend.options.timestep, backend)
        self.actuation = (np.array([backend._hip_limit, backend._knee_limit, backend._hip_gain,
                                    backend._knee_gain, backend._knee_floor]),
                          backend._currents, backend._motor_torque)
        """What :func:`actuate` takes after the command arrays."""
        self.sensing = (self.glue, self.counts, backend._positions, backend._velocities,
                        backend._normal_force, self.scalars, tile.force, obs.foot_pressure,
                        obs.contact)
        """What :func:`sense` takes."""
        self.torques = backend._motor_torque
        """The motor torques at the leg joints (hips, knees, ankles), as the observation's."""
        self.advance = backend.advance
