"""The control loop, written once: every tick the controller turns an observation into a
command, the plant (a backend, or the CPG's own expected contacts) turns the command into the
next observation, which is recorded; a diverged observation or a fall ends it early.

:func:`run_ticks` is the loop; :func:`simulate` runs a whole rollout of a setup through it, as
the phases of its protocol (:class:`Phase`: one for a simulated rollout; in the air, lowering and
on the belt for the hardware validation), with perturbation events between runs of plain ticks.
It takes ``wrap``, the hook a benchmark uses to time the controller, the backend and the recorder
apart. Without a wrap, a compiled controller on MuJoCo or PyBullet runs the same loop's fast path
(:func:`morti_lab.rollout.compiled.fast_ticks`) for the phases that need no per-tick condition.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from morti_lab.executors.timeout import stepping
from morti_lab.results.trace import Trace
from morti_lab.rollout.setup import RolloutSetup, fall_limits, initial_phases

Wrap = Callable[[str, Callable[..., Any]], Callable[..., Any]]
"""``wrap(part, call) -> call``: what the loop calls instead of ``controller``, ``step`` or
``record`` (the part's name)."""


@dataclass(frozen=True)
class Phase:
    """A part of a rollout's protocol: up to ``ticks`` control ticks. ``enter(backend)`` acts
    before its first tick; ``until()``, checked after each tick, ends it early (the next phase
    starts); ``missed(backend)`` acts when it ran all its ticks without ``until`` holding."""

    name: str
    ticks: int
    enter: Callable[[Any], None] | None = None
    until: Callable[[], bool] | None = None
    missed: Callable[[Any], None] | None = None


def run_ticks(controller: Callable[[Any], Any], step: Callable[[Any], Any], obs: Any, ticks: int,
              record: Callable[[Any, Any], None], observers: Iterable[Callable[[], None]] = (),
              fall: tuple[float, ...] | None = None, state: Any = None,
              until: Callable[[], bool] | None = None) -> tuple[Any, int, bool, bool]:
    """Up to ``ticks`` control ticks from observation ``obs``: ``step(controller(obs))``, then
    ``record(obs, state)`` (``state``: the controller, unless given) and each observer. Ends
    early at a diverged observation (not recorded), with ``fall`` = (min body height m,
    max |pitch| rad[, max |roll| rad of a free mount]) at a fall, or when ``until()`` holds
    after a tick. Returns (the last observation, ticks run, diverged, fell)."""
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
        if until is not None and until():
            return obs, ran, False, False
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
             wrap: Wrap = _plain, phases: Sequence[Phase] | None = None) -> tuple[Trace, bool]:
    """Run the rollout from standing still; the trace and whether the physics diverged (or the
    backend stopped). ``frequency`` (the commanded CPG frequency, Hz) goes into the trace's meta,
    with the time each phase began (``meta["phases"]``, name -> s; a phase never reached is
    absent). ``phases``: the protocol, by default one phase ``run`` of the run's ticks.
    Perturbations act between runs of plain ticks (no per-tick work without them), at their
    ticks counted from the start, and each adds its column ``perturbation_<name>``."""
    backend = setup.backend
    phases = (Phase("run", setup.ticks),) if phases is None else tuple(phases)
    recorder = setup.recorder = setup.recorder.holding(sum(p.ticks for p in phases) + 1)
    recorder.clear()
    obs = backend.reset(seed)
    x_start = obs.body_x
    controller.reset(seed, initial_phases(setup))
    calls = (wrap("controller", controller), wrap("step", backend.step),
             wrap("record", recorder.record))
    fall = fall_limits(setup)
    fast = compiled_loop(setup, controller) if wrap is _plain else None
    events = schedule(setup, seed)
    done, diverged, stopped, began = 0, False, False, {}

    def run(ticks: int, until: Callable[[], bool] | None) -> None:
        nonlocal obs, done, diverged, stopped
        obs, ran, diverged, stopped = fast(ticks) if fast is not None and until is None else \
            run_ticks(calls[0], calls[1], obs, ticks, calls[2], setup.observers, fall,
                      state=controller, until=until)
        done += ran

    # Entering the backend arms it; leaving by any path (a fall, an error, the time-out)
    # disarms it. The time-out interrupts only here, and never inside an exclusive backend's step.
    with backend, stepping():
        for phase in phases:
            began[phase.name] = done * backend.control_dt
            if phase.enter is not None:
                phase.enter(backend)
            end, reached = done + phase.ticks, False
            while not (diverged or stopped or reached):
                while events and events[0][0] <= done:
                    for action in events.pop(0)[1]:
                        action(backend)
                if done >= end:
                    break
                run(min(end, events[0][0]) - done if events else end - done, phase.until)
                reached = phase.until is not None and not (diverged or stopped) and phase.until()
            if diverged or stopped:
                break
            if phase.missed is not None and not reached:
                phase.missed(backend)
    meta = {
        "control_dt": backend.control_dt,
        "entrainment_s": setup.timing.entrainment_s,
        "evaluation_s": setup.timing.evaluation_s,
        "frequency": frequency,
        "x_start": x_start,
        "phases": began,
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
