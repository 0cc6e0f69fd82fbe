"""What this distribution takes from morti-lab beyond the registry and the Backend protocol:
the rollout's setup and scoring, the journal and a campaign's file names. Imported from here
alone, so a move inside morti-lab changes one file."""

from __future__ import annotations

from morti_lab.campaign import BEST_PARAMS_FILE, CONFIG_FILE
from morti_lab.config import ConfigError, FileError, RangeError, check_range, to_container
from morti_lab.reflexes.base import recorded_reflex_names
from morti_lab.results.journal import JOURNAL_FILE, Journal, journal_columns, outcome_row, read_rows
from morti_lab.results.recorder import Recorder
from morti_lab.rollout import (
    check_params_file,
    clear_cache,
    controller_for,
    failed_result,
    initial_phases,
    load_params_file,
    note_health,
    rollout_inputs,
    score,
    setup_for,
    write_run,
)

__all__ = [
    "BEST_PARAMS_FILE", "CONFIG_FILE", "ConfigError", "FileError", "JOURNAL_FILE", "Journal",
    "RangeError", "Recorder", "check_params_file", "check_range", "clear_cache", "controller_for",
    "failed_result", "initial_phases", "journal_columns", "load_params_file", "note_health",
    "outcome_row", "read_rows", "recorded_reflex_names", "rollout_inputs", "score", "setup_for",
    "to_container", "write_run",
]
