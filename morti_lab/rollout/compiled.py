"""The control loop as one compiled call (numba) for a compiled controller on the MuJoCo
backend: per tick the controller's kernel, the backend's kernel (currents, ``mj_step``,
sensors) and the recorder's row, then the divergence and fall checks, in the order of the
Python loop, so that the trace is the same. :func:`compiled_runner` gives the runner of a
(setup, controller) pair, or None where the Python loop must run (another backend or
controller, observers, a backend step replaced on the instance, or a FootTile with random
inputs).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit

from morti_lab.backends import mujoco_kernels as plant
from morti_lab.control import kernels as control
from morti_lab.results.trace import PER_LEG_COLUMNS

CHUNK = 1000
"""Ticks per compiled call: a time-out's signal is handled between two calls (2 s simulated)."""
RUNNING, DIVERGED, FELL = 0, 1, 2
_ACTIVITY_ROWS = {"ltd": control.LTD_ON, "etd": control.ETD_ON, "eto": control.ETO_ON,
                  "lto": control.LTO_ON}


@njit(cache=True)
def run_ticks(ticks, fall, legs, flags, counts, constants, links, glue, plant_counts, ctrl,
              qpos, qvel, actuator_force, touch, time, torque_gains, scalars, torques, force,
              pressure, contact, hip_angle, hip_velocity, knee_angle, knee_velocity, hip_current,
              knee_current, hip_enabled, data, count, activity_rows):
    """Up to ``ticks`` ticks; returns (ticks run, RUNNING, DIVERGED or FELL). ``fall`` holds
    (stop at a fall: 0/1, min body height m, max |pitch| rad)."""
    for ran in range(1, ticks + 1):
        control.tick(legs, flags, counts, constants, links, contact, hip_angle, hip_velocity,
                     knee_angle, knee_velocity, hip_current, knee_current, hip_enabled)
        if plant.step(glue, plant_counts, ctrl, qpos, qvel, actuator_force, touch, time,
                      torque_gains, hip_current, knee_current, hip_enabled, scalars, torques,
                      force, pressure, contact):
            return ran, DIVERGED
        row = count[0]
        data[0, row] = scalars[plant.TIME]
        data[1, row] = scalars[plant.BODY_X]
        data[2, row] = scalars[plant.BODY_Z]
        data[3, row] = scalars[plant.BODY_PITCH]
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
        count[0] = row + 1
        if fall[0] != 0.0 and (scalars[plant.BODY_Z] < fall[1]
                               or abs(scalars[plant.BODY_PITCH]) > fall[2]):
            return ran, FELL
    return ticks, RUNNING


def compiled_runner(backend: Any, controller: Any, recorder: Any, observers: Any,
                    fall: tuple[float, float] | None
                    ) -> Callable[[int], tuple[Any, int, bool, bool]] | None:
    """``run(ticks) -> (observation, ticks run, diverged, fell)`` over the compiled loop, or
    None where it does not apply (the Python loop runs instead). ``fall``: (min body height m,
    max |pitch| rad) of a fall that ends the run, or None."""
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
    enabled = {name for name in controller.reflexes}
    activity_rows = np.array([_ACTIVITY_ROWS[name] if name in enabled else -1
                              for name in recorder.reflexes], dtype=np.intp)
    if any(type(controller.reflexes[name]).name != name for name in enabled):
        return None
    limits = np.zeros(3) if fall is None else np.array([1.0, fall[0], fall[1]])
    arguments = (
        limits, *controller.kernel_arguments(), *glue.arguments, *glue.outputs, obs.hip_angle,
        obs.hip_velocity, obs.knee_angle, obs.knee_velocity, command.hip_current,
        command.knee_current, command.hip_enabled, recorder.data, recorder.count, activity_rows)

    capacity = recorder.data.shape[1]

    def run(ticks: int) -> tuple[Any, int, bool, bool]:
        if len(recorder) + ticks > capacity:
            raise ValueError(f"the recorder holds {capacity} ticks: {len(recorder)} recorded, "
                             f"{ticks} more asked for")
        done, status = 0, RUNNING
        glue.start()
        try:
            while done < ticks and status == RUNNING:
                ran, status = run_ticks(min(CHUNK, ticks - done), *arguments)
                done += ran
        finally:
            glue.finish(status == DIVERGED)
        return obs, done, status == DIVERGED, status == FELL

    return run
