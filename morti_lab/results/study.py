"""``task.storage``: every journal row mirrored into an Optuna study, for optuna-dashboard.

``rollouts.csv`` stays the source of truth; the study follows it. A row goes to the study only
after it is durable in the journal, as a finished trial: the parameters with their
distributions, the cost as the value (a failed rollout: a failed trial without one), and the
journal's other columns (terms, reflex activities, distance, x_body, normalised torque, ...) as
user attributes, with ``index`` the journal row. A multi-objective campaign's study has one
direction per objective (``maximize`` for those in ``task.maximize``) and the objectives as
values. Proposals the CPG rejected (``rejected.csv``) are failed trials too, with the user
attribute ``rejected`` (their row in ``rejected.csv``) instead of ``index``. The optimiser's
sampler attributes (an NSGA-II trial's generation) go with each trial.

Opening the mirror adds the rows and rejected proposals the study lacks (a campaign killed
between the two writes, or a resume into a new storage), so after it the study's trials are the
journal's rows and ``rejected.csv``'s, and nothing else. An Optuna optimiser of a resumed
campaign is then rebuilt from the study (:meth:`StudyMirror.history`), a journal-only one from
``rollouts.csv``. Storage: ``sqlite:///<file>`` (any SQLAlchemy URL with ``://``) or a path
without ``://``, Optuna's journal file (``JournalStorage(JournalFileBackend(path))``).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from morti_lab.config import ConfigError, RangeError
from morti_lab.extras import require
from morti_lab.optimizers.space import SearchSpace
from morti_lab.results.pareto import objective_vector

log = logging.getLogger(__name__)

INDEX_ATTR = "index"
"""The user attribute holding a trial's journal row."""
REJECTED_ATTR = "rejected"
"""The user attribute holding a rejected proposal's row in ``rejected.csv``."""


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


@dataclass(frozen=True)
class Told:
    """One trial of the study as the optimiser was told it: the point, the values to minimise
    (None: told as failed) and the sampler's attributes."""

    point: dict[str, float]
    values: list[float] | None
    system_attrs: dict[str, Any]


class StudyMirror:
    """The study ``study_name`` in ``url``, kept equal to a journal's rows.

    ``objectives`` (with ``maximize``) makes it a multi-objective study of those journal
    columns; without them it has the one value ``cost``. ``failure_penalty`` is the cost a
    single-objective optimiser is told for a failed rollout or a rejected proposal.
    """

    def __init__(
        self,
        url: str,
        study_name: str,
        space: SearchSpace,
        objectives: Sequence[str] | None = None,
        maximize: Sequence[str] = (),
        failure_penalty: float = 100.0,
    ) -> None:
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self._optuna = optuna
        self.url = url
        self.space = space
        self.objectives = list(objectives) if objectives else None
        self.maximize = set(maximize)
        self.failure_penalty = failure_penalty
        self._distributions = {
            d.name: optuna.distributions.FloatDistribution(d.low, d.high) for d in space.dimensions
        }
        directions = [
            "maximize" if name in self.maximize else "minimize"
            for name in (self.objectives or ["cost"])
        ]
        try:
            self.study = optuna.create_study(
                storage=open_storage(url),
                study_name=study_name,
                directions=directions,
                load_if_exists=True,
            )
        except Exception as error:  # a storage that cannot be opened: one line
            raise ConfigError("task.storage", url, f"cannot be opened: {error}") from None
        stored = [d.name.lower() for d in self.study.directions]
        if stored != directions:
            wanted = "minimising the cost" if self.objectives is None else (
                "with the objectives " + ", ".join(self.objectives)
            )
            raise ConfigError(
                "task.study_name",
                study_name,
                f"in {url} has the directions [{', '.join(stored)}], not a study {wanted} "
                f"([{', '.join(directions)}]); choose another task.study_name",
            )
        self._mirrored = self._indices(INDEX_ATTR)
        self._rejected = self._indices(REJECTED_ATTR)

    def _indices(self, attr: str) -> set[int]:
        trials = self.study.get_trials(deepcopy=False)
        return {int(t.user_attrs[attr]) for t in trials if attr in t.user_attrs}

    def sync(
        self,
        rows: Sequence[dict[str, Any]],
        rejected: Sequence[Mapping[str, float]] = (),
    ) -> int:
        """Add the journal ``rows`` and ``rejected`` proposals the study lacks; returns how many
        were added. A study with rows the journal does not have belongs to another campaign:
        :class:`ConfigError`."""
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
        for position, point in enumerate(rejected):
            if position not in self._rejected:
                self.add_rejected(point, position)
                added += 1
        return added

    def _values(self, row: Mapping[str, Any]) -> list[float] | None:
        """The trial's values (None: a failed trial), raw as the study's directions expect."""
        if self.objectives is None:
            return None if bool(row["failed"]) else [float(row["cost"])]
        return objective_vector(row, self.objectives, ())

    def add(self, row: dict[str, Any], system_attrs: Mapping[str, Any] | None = None) -> None:
        """Mirror one journal row (already durable in the journal)."""
        attrs = {
            key: _attr(value)
            for key, value in row.items()
            if key not in self._distributions and key != "failed"
        }
        attrs["failed"] = bool(row["failed"])
        point = {name: float(row[name]) for name in self.space.names}
        self._add_trial(point, self._values(row), attrs, system_attrs)
        self._mirrored.add(int(row["index"]))

    def add_rejected(
        self,
        point: Mapping[str, float],
        position: int,
        reason: str = "",
        system_attrs: Mapping[str, Any] | None = None,
    ) -> None:
        """Mirror a proposal the CPG rejected (row ``position`` of ``rejected.csv``): a failed
        trial, told to the optimiser at the failure penalty."""
        attrs = {REJECTED_ATTR: position, "cost": self.failure_penalty, "failed": True}
        if reason:
            attrs["failure_reason"] = reason
        values = {name: float(point[name]) for name in self.space.names}
        self._add_trial(values, None, attrs, system_attrs)
        self._rejected.add(position)

    def _add_trial(
        self,
        point: dict[str, float],
        values: list[float] | None,
        user_attrs: dict[str, Any],
        system_attrs: Mapping[str, Any] | None,
    ) -> None:
        TrialState = self._optuna.trial.TrialState
        self.study.add_trial(
            self._optuna.trial.create_trial(
                params=point,
                distributions=self._distributions,
                values=values,
                state=TrialState.FAIL if values is None else TrialState.COMPLETE,
                user_attrs=user_attrs,
                system_attrs=dict(system_attrs or {}),
            )
        )

    def add_quietly(
        self, row: dict[str, Any], system_attrs: Mapping[str, Any] | None = None
    ) -> None:
        """:meth:`add`, a storage error logged instead of raised (the journal has the row; the
        next resume adds it)."""
        try:
            self.add(row, system_attrs)
        except Exception as error:  # the campaign goes on: the journal is the truth
            log.warning("rollout %s not mirrored to %s: %s", row["index"], self.url, error)

    def add_rejected_quietly(
        self,
        point: Mapping[str, float],
        position: int,
        reason: str,
        system_attrs: Mapping[str, Any] | None = None,
    ) -> None:
        """:meth:`add_rejected`, a storage error logged instead of raised."""
        try:
            self.add_rejected(point, position, reason, system_attrs)
        except Exception as error:  # the campaign goes on: rejected.csv is the truth
            log.warning("rejected proposal %d not mirrored to %s: %s", position, self.url, error)

    def history(self) -> list[Told]:
        """The study's trials as the optimiser is told them, journal rows first (in journal
        order), then the rejected proposals: a single-objective trial with its journal cost (a
        failed one at the penalty), a multi-objective one with its objectives to minimise (a
        failed one without values)."""
        trials = self.study.get_trials(deepcopy=False)
        rows = sorted(
            (t for t in trials if INDEX_ATTR in t.user_attrs),
            key=lambda t: int(t.user_attrs[INDEX_ATTR]),
        )
        rejected = sorted(
            (t for t in trials if REJECTED_ATTR in t.user_attrs),
            key=lambda t: int(t.user_attrs[REJECTED_ATTR]),
        )
        told = []
        for trial in [*rows, *rejected]:
            if self.objectives is None:
                values: list[float] | None = [float(trial.user_attrs["cost"])]
            elif trial.values is None:
                values = None
            else:
                values = [
                    -v if name in self.maximize else v
                    for name, v in zip(self.objectives, trial.values, strict=True)
                ]
            told.append(Told(dict(trial.params), values, dict(trial.system_attrs)))
        return told


def _attr(value: Any) -> Any:
    """A JSON-safe user attribute (non-finite numbers and missing cells as None)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
