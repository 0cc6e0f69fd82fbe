"""``task.storage``: every journal row mirrored into an Optuna study, for optuna-dashboard.

``rollouts.csv`` stays the source of truth (resume reads it); the study follows it. A row goes
to the study only after it is durable in the journal, as a finished trial: the parameters with
their distributions, the cost as the value (a failed rollout: a failed trial without one), and
the journal's other columns (terms, reflex activities, distance, x_body, normalised torque,
...) as user attributes, with ``index`` the journal row. Opening the mirror adds the rows the
study lacks (a campaign killed between the two writes), so after a resume the study's finished
trials are the journal's rows. Storage: ``sqlite:///<file>`` (any SQLAlchemy URL with ``://``)
or a path without ``://``, Optuna's journal file (``JournalStorage(JournalFileBackend(path))``).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from morti_lab.config import ConfigError, RangeError
from morti_lab.extras import require
from morti_lab.optimizers.space import SearchSpace

log = logging.getLogger(__name__)

INDEX_ATTR = "index"
"""The user attribute holding a trial's journal row."""


def storage_file(url: str) -> Path | None:
    """The local file ``url`` names: a sqlite database or a journal file (None: a server)."""
    if url.startswith("sqlite:///"):
        return Path(url[len("sqlite:///") :])
    if "://" in url:
        return None
    return Path(url)


def check_storage(url: str | None, name: str = "storage") -> None:
    """Raise :class:`RangeError` (for the options field ``name``) unless ``url``'s file can be
    made or written (nothing is created here)."""
    if url is None:
        return
    if not url.strip():
        raise RangeError(name, url, "must be sqlite:///<file> or a journal file path")
    if url.startswith("sqlite:") and not url.startswith("sqlite:///"):
        raise RangeError(name, url, "a sqlite storage is sqlite:///<file>")
    path = storage_file(url)
    if path is None:
        return
    if path.is_dir():
        raise RangeError(name, url, f"{path} is a directory, not a file")
    parent = path.absolute().parent
    if not parent.is_dir():
        raise RangeError(name, url, f"{parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK) or path.exists() and not os.access(path, os.W_OK):
        raise RangeError(name, url, f"{path} cannot be written")


def open_storage(url: str) -> Any:
    """The Optuna storage of ``url`` (see the module docstring)."""
    optuna = require("optuna", "task.storage")

    if "://" in url:
        return optuna.storages.RDBStorage(url)
    from optuna.storages.journal import JournalFileBackend, JournalStorage

    return JournalStorage(JournalFileBackend(str(url)))


class StudyMirror:
    """The study ``study_name`` in ``url``, kept equal to a journal's rows."""

    def __init__(self, url: str, study_name: str, space: SearchSpace) -> None:
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self._optuna = optuna
        self.url = url
        self.space = space
        self._distributions = {
            d.name: optuna.distributions.FloatDistribution(d.low, d.high) for d in space.dimensions
        }
        try:
            self.study = optuna.create_study(
                storage=open_storage(url),
                study_name=study_name,
                direction="minimize",
                load_if_exists=True,
            )
        except Exception as error:  # a storage that cannot be opened: one line
            raise ConfigError("task.storage", url, f"cannot be opened: {error}") from None
        if self.study.directions != [optuna.study.StudyDirection.MINIMIZE]:
            raise ConfigError(
                "task.study_name", study_name, f"in {url} is not a single-objective minimisation"
            )
        self._mirrored = self._indices()

    def _indices(self) -> set[int]:
        trials = self.study.get_trials(deepcopy=False)
        return {int(t.user_attrs[INDEX_ATTR]) for t in trials if INDEX_ATTR in t.user_attrs}

    def sync(self, rows: Sequence[dict[str, Any]]) -> int:
        """Add the journal ``rows`` the study lacks; returns how many were added. A study with
        rows the journal does not have belongs to another campaign: :class:`ConfigError`."""
        extra = sorted(i for i in self._mirrored if i >= len(rows))
        if extra:
            raise ConfigError(
                "task.study_name",
                self.study.study_name,
                f"in {self.url} holds trials of rollout {extra[0]}, which the journal lacks: "
                "it mirrors another campaign; choose another task.study_name",
            )
        added = 0
        for row in rows:
            if int(row["index"]) not in self._mirrored:
                self.add(row)
                added += 1
        return added

    def add(self, row: dict[str, Any]) -> None:
        """Mirror one journal row (already durable in the journal)."""
        TrialState = self._optuna.trial.TrialState
        failed = bool(row["failed"])
        attrs = {
            key: _attr(value)
            for key, value in row.items()
            if key not in self._distributions and key != "failed"
        }
        attrs["failed"] = failed
        trial = self._optuna.trial.create_trial(
            params={name: float(row[name]) for name in self.space.names},
            distributions=self._distributions,
            value=None if failed else float(row["cost"]),
            state=TrialState.FAIL if failed else TrialState.COMPLETE,
            user_attrs=attrs,
        )
        self.study.add_trial(trial)
        self._mirrored.add(int(row["index"]))

    def add_quietly(self, row: dict[str, Any]) -> None:
        """:meth:`add`, a storage error logged instead of raised (the journal has the row; the
        next resume adds it)."""
        try:
            self.add(row)
        except Exception as error:  # the campaign goes on: the journal is the truth
            log.warning("rollout %s not mirrored to %s: %s", row["index"], self.url, error)


def _attr(value: Any) -> Any:
    """A JSON-safe user attribute (non-finite numbers and missing cells as None)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
