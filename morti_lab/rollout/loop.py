"""The control loop, written once: every tick the controller turns an observation into a
command, the plant (a backend, or the CPG's own expected contacts) turns the command into the
next observation, which is recorded; a diverged observation or a fall ends it early.

:func:`run_ticks` is the loop; :func:`simulate` runs a whole rollout of a setup through it
(perturbation events between runs of plain ticks) and takes ``wrap``, the hook a benchmark uses
to time the controller, the backend and the recorder apart. Without a wrap, a compiled
controller on MuJoCo or PyBullet runs the same loop compiled (:mod:`morti_lab.rollout.compiled`).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Iterable
from typing import Any

from morti_lab.executors.timeout import stepping
from morti_lab.results.trace import Trace
from morti_lab.rollout.setup import RolloutSetup, fall_limits, initial_phases

Wrap = Callable[[str, Callable[..., Any]], Callable[..., Any]]
"""``wrap(part, call) -> call``: what the loop calls instead of ``controller``, ``step`` or
``record`` (the part's name)."""


def run_ticks(controller: Callable[[Any], Any], step: Callable[[Any], Any], obs: Any, ticks: int,
              record: Callable[[Any, Any], None], observers: Iterable[Callable[[], None]] = (),
              fall: tuple[float, ...] | None = None, state: Any = None
              ) -> tuple[Any, int, bool, bool]:
    """Up to ``ticks`` control ticks from observation ``obs``: ``step(controller(obs))``, then
    ``record(obs, state)`` (``state``: the controller, unless given) and each observer. Ends
    early at a diverged observation (not recorded) or, with ``fall`` = (min body height m,
    max |pitch| rad[, max |roll| rad of a free mount]), at a fall. Returns (the last
    observation, ticks run, diverged, fell)."""
    state = controller if state is None else state
    max_roll = fall[2] if fall is not None and len(fall) > 2 else None
    observers = tuple(observers)
    for ran in range(1, ticks + 1):
        obs = step(controller(obs))
        if obs.diverged:
            return obs, ran, True, False
        record(obs, state)
        for observe in observers:
            observe()
        if fall is not None and (obs.body_z < fall[0] or abs(obs.body_pitch) > fall[1] or (
                max_roll is not None and abs(obs.body_roll) > max_roll)):
            return obs, ran, False, True
    return obs, ticks, False, False


def _plain(part: str, call: Callable[..., Any]) -> Callable[..., Any]:
    return call


def compiled_loop(setup: RolloutSetup, controller: Any) -> Any:
    """The compiled loop's runner for this setup and controller (``run(ticks)`` returning what
    :func:`run_ticks` returns), or None: without numba, for the python engine, a backend
    without compiled glue (``kernel_glue``), observers, or random sensor inputs
    (:mod:`morti_lab.rollout.compiled`)."""
    if importlib.util.find_spec("numba") is None:
        return None
    from morti_lab.rollout.compiled import compiled_runner

    return compiled_runner(setup.backend, controller, setup.recorder, setup.observers,
                           fall_limits(setup))


def simulate(setup: RolloutSetup, controller: Any, seed: int, frequency: float,
             wrap: Wrap = _plain) -> tuple[Trace, bool]:
    """Run the rollout from standing still; the trace and whether the physics diverged.
    ``frequency`` (the commanded CPG frequency, Hz) goes into the trace's meta. Perturbations
    act between runs of plain ticks (no per-tick work without them) and each adds its column
    ``perturbation_<name>`` to the trace."""
    backend, recorder = setup.backend, setup.recorder
    recorder.clear()
    obs = backend.reset(seed)
    x_start = obs.body_x
    controller.reset(seed, initial_phases(setup))
    calls = (wrap("controller", controller), wrap("step", backend.step),
             wrap("record", recorder.record))
    fall = fall_limits(setup)
    fast = compiled_loop(setup, controller) if wrap is _plain else None
    done, diverged = 0, False
    # Entering the backend arms it; leaving by any path (a fall, an error, the time-out)
    # disarms it. The time-out interrupts only here, and never inside an exclusive backend's step.
    with backend, stepping():
        for at, actions in [*schedule(setup, seed), (setup.ticks, [])]:
            if at > done:
                obs, ran, diverged, stopped = fast(at - done) if fast is not None else run_ticks(
                    calls[0], calls[1], obs, at - done, calls[2], setup.observers, fall,
                    state=controller)
                done += ran
                if diverged or stopped:
                    break
            for action in actions:
                action(backend)
    meta = {
        "control_dt": backend.control_dt,
        "entrainment_s": setup.timing.entrainment_s,
        "evaluation_s": setup.timing.evaluation_s,
        "frequency": frequency,
        "x_start": x_start,
    }
    trace = recorder.trace(meta)
    for perturbation in setup.perturbations:
        trace.columns[f"perturbation_{perturbation.name}"] = perturbation.activity(
            trace, seed, setup.robot)
    return trace, diverged


def schedule(setup: RolloutSetup, seed: int) -> list[tuple[int, list[Any]]]:
    """The perturbations' timed actions at ``seed`` by control tick, in tick order."""
    dt = setup.backend.control_dt
    by_tick: dict[int, list[Any]] = {}
    for perturbation in setup.perturbations:
        for time_s, action in perturbation.events(seed):
            tick = int(round(time_s / dt))
            if tick < setup.ticks:
                by_tick.setdefault(tick, []).append(action)
    return sorted(by_tick.items())
