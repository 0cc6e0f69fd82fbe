"""The files a campaign keeps in its run directory, the check that each can be written, and the
atomic replacement of one."""

from __future__ import annotations

import os
from pathlib import Path

from morti_lab.campaign.safety import SAFETY_FILE
from morti_lab.config import FileError
from morti_lab.results.journal import JOURNAL_FILE

CONFIG_FILE = "campaign_config.yaml"
SUMMARY_FILE = "campaign.json"
BEST_PARAMS_FILE = "best_params.yaml"
LOG_FILE = "campaign.log"
REJECTED_FILE = "rejected.csv"
"""Points rejected before a rollout was spent on them (not rollouts: not journalled): by the CPG,
or on a real machine by the fall envelope."""
OUTPUT_FILES = (
    JOURNAL_FILE, CONFIG_FILE, LOG_FILE, SUMMARY_FILE, BEST_PARAMS_FILE, REJECTED_FILE,
    SAFETY_FILE,
)
"""Every file a campaign writes in its run directory."""


def check_writable(run_dir: Path, names: tuple[str, ...]) -> None:
    """Raise :class:`FileError` for the first file in ``run_dir`` that could not be written
    (an existing one opened for appending, a new one created in its directory)."""
    directory_ok = os.access(run_dir, os.W_OK | os.X_OK)
    for name in names:
        path = run_dir / name
        if path.exists():
            try:
                with path.open("a"):
                    pass
            except OSError as error:
                raise FileError(path, f"cannot be written ({error.strerror})") from None
        elif not directory_ok:
            raise FileError(path, f"cannot be created: {run_dir} is not writable")


def replace_file(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (a temporary file beside it, renamed over it)."""
    temporary = path.with_name(path.name + ".tmp")
    with temporary.open("w", encoding="utf-8") as file:
        file.write(text)
        file.flush()
        os.fsync(file.fileno())
    temporary.replace(path)

