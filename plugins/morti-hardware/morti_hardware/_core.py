"""What this distribution takes from morti-lab's internals beyond the plugin API: the rollout's
setup, loop and scoring, the CPG's parameters, the journal and a campaign's file names. The
plugin API (the registry, the Backend protocol, the config checks, the time-out guard) is
imported where it is used, as by any plugin; so are the parts only some runs need (the MuJoCo
backend the emulator runs, the figures). Every other morti_lab import comes through here, so a
move inside morti-lab changes one file."""

from __future__ import annotations

from morti_lab.campaign import BEST_PARAMS_FILE, CONFIG_FILE
from morti_lab.config import ConfigError, FileError, RangeError, build, check_range, to_container
from morti_lab.cpg.params import CpgParams
from morti_lab.executors.base import worker_name
from morti_lab.reflexes.base import recorded_reflex_names
from morti_lab.results.journal import JOURNAL_FILE, Journal, journal_columns, outcome_row, read_rows
from morti_lab.rollout import (
    Phase,
    check_params_file,
    clear_cache,
    controller_for,
    failed_result,
    load_params_file,
    note_health,
    rollout_inputs,
    score,
    setup_for,
    simulate,
    write_run,
)

__all__ = [
    "BEST_PARAMS_FILE", "CONFIG_FILE", "ConfigError", "CpgParams", "FileError", "JOURNAL_FILE",
    "Journal", "Phase", "RangeError", "build", "check_params_file", "check_range", "clear_cache",
    "controller_for", "failed_result", "journal_columns", "load_params_file", "note_health",
    "outcome_row", "read_rows", "recorded_reflex_names", "rollout_inputs", "score", "setup_for",
    "simulate", "to_container", "worker_name", "write_run",
]
