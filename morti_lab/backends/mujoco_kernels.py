"""The MuJoCo backend's step as compiled code (numba): motor currents into ``data.ctrl``,
``mj_step`` through its C entry point, the divergence checks, the applied torques and the
FootTile lag and sample, on MuJoCo's own arrays, the same operations in the same order as
:meth:`morti_lab.backends.mujoco.MujocoBackend.step`. :func:`bind` gathers the arrays and
addresses of one backend; a compiled rollout loop calls :func:`step` once per control tick.
"""

from __future__ import annotations

import ctypes
import os
from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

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

CONTROL_DT = 0
"""The entry of the float constants ``glue`` that is MuJoCo's own (the rest: glue.py)."""
# Entries of the integer state ``counts``.
(STEP_ADDRESS, MODEL_ADDRESS, DATA_ADDRESS, SUBSTEPS, CONTACT_EVERY, PITCH_DOF, LATERAL_QPOS,
 ROLL_QPOS, TICK) = range(9)
COUNTS = 9


@intrinsic
def _call_step(typingctx, function, model, data):
    """``function(model, data)`` for a C function ``void f(const mjModel*, mjData*)`` given by
    its address (all three as integers)."""
    signature = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, sig, args):
        pointer = ir.IntType(8).as_pointer()
        function_type = ir.FunctionType(ir.VoidType(), [pointer, pointer])
        callee = builder.inttoptr(args[0], function_type.as_pointer())
        builder.call(callee, [builder.inttoptr(args[1], pointer),
                              builder.inttoptr(args[2], pointer)])
        return context.get_dummy_value()

    return signature, codegen


@njit(cache=True)
def physics(counts):
    """``control_substeps`` calls of ``mj_step``."""
    for _ in range(counts[SUBSTEPS]):
        _call_step(counts[STEP_ADDRESS], counts[MODEL_ADDRESS], counts[DATA_ADDRESS])


@njit(cache=True)
def replay(counts, ctrl, controls):
    """Bare physics: one control period per row of ``controls`` (the ``data.ctrl`` of a step)."""
    for row in range(controls.shape[0]):
        for j in range(ctrl.shape[0]):
            ctrl[j] = controls[row, j]
        physics(counts)


@njit(cache=True)
def step(glue, counts, ctrl, qpos, qvel, actuator_force, touch, time, torque_gains,
         hip_current, knee_current, hip_enabled, scalars, torques, force, pressure, contact):
    """One control period (the Python step's operations in its order); returns whether the
    physics diverged (a speed above the limit, non-finite, or MuJoCo's own reset)."""
    for leg in range(4):
        ctrl[leg] = hip_current[leg] if hip_enabled[leg] else 0.0
        ctrl[4 + leg] = knee_current[leg]
    physics(counts)
    tick = counts[TICK] + 1
    counts[TICK] = tick
    speed = 0.0
    for dof in range(qvel.shape[0]):
        speed += qvel[dof] * qvel[dof]
    now = time[0]
    if not speed < glue[MAX_SPEED_SQ] or abs(now - tick * glue[CONTROL_DT]) > 1e-6:
        return True
    scalars[TIME] = now
    scalars[BODY_X], scalars[BODY_Z], scalars[BODY_PITCH] = qpos[0], qpos[1], qpos[2]
    scalars[BODY_PITCH_RATE] = qvel[counts[PITCH_DOF]]
    if counts[LATERAL_QPOS] >= 0:
        scalars[BODY_Y] = qpos[counts[LATERAL_QPOS]]
    if counts[ROLL_QPOS] >= 0:
        scalars[BODY_ROLL] = qpos[counts[ROLL_QPOS]]
    for j in range(8):
        torques[j] = actuator_force[j] * torque_gains[j]
    foot_tile(glue, tick, counts[CONTACT_EVERY], touch, force, pressure, contact)
    return False


def _step_address(mujoco: Any) -> int:
    """The address of ``mj_step`` in the MuJoCo library the bindings loaded."""
    directory = os.path.dirname(mujoco.__file__)
    names = [n for n in os.listdir(directory) if n.startswith("libmujoco.so")]
    if len(names) != 1:
        raise RuntimeError(f"expected one libmujoco.so beside the bindings, found {names}")
    library = ctypes.CDLL(os.path.join(directory, names[0]))
    return int(ctypes.cast(library.mj_step, ctypes.c_void_p).value)


def time_view(data: Any) -> np.ndarray:
    """A one-element array over ``data.time``: found as the word that follows the bindings'
    ``data.time`` between the start of mjData and its ``qpos`` pointer (mjdata.h: the info
    header, then the buffers and pointers)."""
    base, qpos = data._address, data.qpos.ctypes.data
    word, double = ctypes.c_size_t.from_address, ctypes.c_double.from_address
    end = next((offset for offset in range(0, 1 << 24, 8) if word(base + offset).value == qpos),
               None)
    if end is None:
        raise RuntimeError("mjData's qpos pointer not found")
    saved = data.time
    try:
        data.time = 0.123456789
        found = [offset for offset in range(0, end, 8)
                 if double(base + offset).value == 0.123456789]
        data.time = 98.7654321
        found = [offset for offset in found if double(base + offset).value == 98.7654321]
    finally:
        data.time = saved
    if len(found) != 1:
        raise RuntimeError("mjData's time not found")
    return np.ctypeslib.as_array((ctypes.c_double * 1).from_address(base + found[0]))


class Glue(KernelGlue):
    """The arrays and addresses of one :class:`~morti_lab.backends.mujoco.MujocoBackend` that
    :func:`step` works on."""

    def __init__(self, backend: Any) -> None:
        import mujoco

        d, tile = backend.data, backend._foot_tile
        super().__init__(backend, np.zeros(COUNTS, dtype=np.intp), TICK)
        self.glue = glue_constants(backend.control_dt, backend)
        self.counts[:TICK] = (_step_address(mujoco), backend.model._address, d._address,
                              backend.options.control_substeps, backend._contact_every,
                              backend._pitch_dof, *lateral_and_roll(backend))
        obs = backend.observation
        self.arguments = (
            self.glue, self.counts, d.ctrl, d.qpos, d.qvel, d.actuator_force, backend._touch,
            time_view(d), backend._torque_gains)
        """What :func:`step` takes before the command arrays."""
        self.outputs = (self.scalars, backend._torques, tile.force, obs.foot_pressure,
                        obs.contact)
        """What :func:`step` takes after the command arrays."""
