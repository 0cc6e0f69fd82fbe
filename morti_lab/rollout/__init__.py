"""One rollout, below the tasks: the setup of a validated run (:mod:`.setup`, with the cache of
backends and :func:`released`), the control loop (:mod:`.loop`), the scored rollout
(:mod:`.evaluate`; one scored against a calibration target is ``task=calibrate``'s
evaluator, above this package) and the inputs a task starts one
from (:mod:`.inputs`). Tasks, executors and backends of real robots use this
package; it imports no task.
"""

from morti_lab.rollout.evaluate import (
    RESULT_FILE,
    TRACE_FILE,
    evaluate,
    evaluate_with_trace,
    failed_result,
    note_health,
    score,
    write_run,
)
from morti_lab.rollout.inputs import check_params_file, load_params_file, rollout_inputs
from morti_lab.rollout.loop import Phase, run_ticks, schedule, simulate
from morti_lab.rollout.setup import (
    RolloutSetup,
    clear_cache,
    controller_for,
    fall_limits,
    initial_phases,
    motor_constants,
    released,
    setup_for,
)

__all__ = [
    "Phase",
    "RESULT_FILE",
    "TRACE_FILE",
    "RolloutSetup",
    "check_params_file",
    "clear_cache",
    "controller_for",
    "evaluate",
    "evaluate_with_trace",
    "failed_result",
    "fall_limits",
    "initial_phases",
    "load_params_file",
    "motor_constants",
    "note_health",
    "released",
    "rollout_inputs",
    "run_ticks",
    "schedule",
    "score",
    "setup_for",
    "simulate",
    "write_run",
]
