"""A search over a journal: the optimiser proposes, the executor runs rollouts with
``workers`` in flight (one more is asked as each finishes), each finished rollout goes to
rollouts.csv before the optimiser is told; ``task.resume=<run dir>`` continues a stopped search
there. ``task=campaign`` (the CPG) and ``task=calibrate`` (robot keys) each run one. At the end:
campaign.json and best_params.yaml. A damaged or unwritable run directory stops the search before
its first rollout with one line naming the file. The operator's gate (``task.gate``) and, on a
real machine (``backend=hardware``), the fall envelope are :mod:`morti_lab.campaign_safety`'s.
"""

from __future__ import annotations

import copy
import csv
import io
import json
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from omegaconf import DictConfig, OmegaConf

from morti_lab import registry
from morti_lab.campaign_safety import (
    ENVELOPE_REASON,
    SAFETY_FILE,
    FallEnvelope,
    OperatorGate,
    SafetyRecord,
    loop_summary,
    read_safety,
)
from morti_lab.config import (
    ConfigError,
    FileError,
    build,
    to_container,
)
from morti_lab.cpg.params import CpgParams
from morti_lab.executors.base import (
    Evaluation,
    Executor,
    Job,
    Outcome,
    evaluator_target,
    load_evaluator,
)
from morti_lab.executors.ray_executor import RAYLET_LOGGER
from morti_lab.optimizers.base import Optimizer
from morti_lab.reflexes.base import recorded_reflex_names
from morti_lab.results.journal import (
    JOURNAL_FILE,
    Journal,
    checked_rows,
    journal_columns,
    outcome_row,
)
from morti_lab.results.pareto import objective_vector, pareto_front
from morti_lab.results.progress import Progress
from morti_lab.results.study import StudyMirror
from morti_lab.results.utilisation import utilisation
from morti_lab.spec import RunSpec, upgrade_stored, validate_run

log = logging.getLogger(__name__)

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
MAX_REJECTED_IN_A_ROW = 500
"""Proposals rejected one after another (by the CPG or the fall envelope) before the campaign
gives up on its space."""


def check_campaign(spec: RunSpec) -> None:
    """The checks a resume needs before anything is written (run by the command's preflight on
    the config the resume will run, :func:`resumed_config`): the journal's rows and header, the
    budget, every output file writable."""
    resume = spec.task.options.resume
    if not resume:
        return
    run_dir = Path(resume)
    rows = checked_rows(run_dir / JOURNAL_FILE, _columns(spec))
    _check_budget(run_dir, spec, len(rows))
    check_writable(run_dir, OUTPUT_FILES)


TAKEN_ON_RESUME = ("task.rollouts", "task.storage", "task.study_name", "task.gate")
"""Keys a resume takes from its command line where given: the budget may grow, the journal
may be mirrored to another Optuna storage (the study is filled from the journal), the operator
may confirm rollouts otherwise."""
MAY_CHANGE_ON_RESUME = ("task.resume", "executor", *TAKEN_ON_RESUME)
"""Keys (and sections) a resume's command line may set to other values than the stored ones
(``executor``: the rollouts may run elsewhere). ``hydra.*`` is never compared."""
_ABSENT = object()


def resumed_config(current: dict[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """The config a resume of ``current["task"]["resume"]`` really runs: the stored
    campaign_config.yaml with ``executor`` and (where given) ``task.rollouts`` of ``current``.

    Only the keys the command line sets (``overrides``, Hydra's override strings) are compared
    with the stored config; a config-group choice (``optimizer=tpe``) is compared by its
    ``name`` where the section has one, else as the whole section. Any other key that differs
    raises :class:`ConfigError` naming the key, the stored value and the given one. Keys left at
    their defaults are taken from the stored config, even where the defaults changed since."""
    run_dir = Path(current["task"]["resume"])
    task = current["task"].get("name")
    stored = _stored_config(run_dir, _journal_of(task))
    stored_task = stored.get("task")
    if isinstance(stored_task, dict) and stored_task.get("name") not in (None, task):
        raise ConfigError(
            "task.resume", str(run_dir), f"holds a task={stored_task['name']} run, not task={task}"
        )
    given = _given_keys(overrides)
    for key, is_choice in given:
        new = _select(current, key)
        old = _select(stored, key)
        if is_choice and isinstance(new, dict) and "name" in new:
            key, new, old = f"{key}.name", new["name"], _select(stored, f"{key}.name")
        difference = _first_difference(key, old, new)
        if difference is not None:
            where, old_value, new_value = difference
            raise ConfigError(
                where,
                _shown(new_value),
                f"the campaign in {run_dir} ran with {where}={_shown(old_value)} "
                f"({CONFIG_FILE}); a resume may change only task.rollouts, task.storage, "
                "task.study_name, task.gate and executor.*",
            )
    resumed = copy.deepcopy(stored)
    resumed["executor"] = copy.deepcopy(current["executor"])
    if isinstance(stored_task, dict):
        resumed["task"]["resume"] = str(run_dir)
        given_all = {key for key, _ in given_overrides_keys(overrides)}
        for key in TAKEN_ON_RESUME:
            name = key.split(".", 1)[1]
            if key in given_all and name in current["task"]:
                resumed["task"][name] = current["task"][name]
    return resumed


def resolve_run(cfg: Any, overrides: Sequence[str]) -> tuple[Any, RunSpec]:
    """The config a run really runs and its spec: ``cfg`` itself, or for a resume
    (``task.resume`` set) its :func:`resumed_config`. ``overrides``: the command line's."""
    if isinstance(cfg, DictConfig):
        resume = OmegaConf.select(cfg, "task.resume", default=None)
    else:
        resume = (cfg.get("task") or {}).get("resume") if isinstance(cfg, dict) else None
    if not resume:
        return cfg, validate_run(cfg)
    resumed = resumed_config(_plain(cfg), overrides)
    try:
        spec = validate_run(OmegaConf.create(resumed))
    except ConfigError as error:
        if error.key == "task.rollouts" or error.key.startswith("executor"):
            raise  # a value of the command line
        problem = f"{error.key}: {error.allowed}" if error.value is None else str(error)
        raise FileError(Path(resume) / CONFIG_FILE, problem) from None
    return resumed, spec


def command_line_overrides(cfg: Any) -> list[str]:
    """The override strings of the command line that composed ``cfg``: its ``hydra`` section's
    (``compose(..., return_hydra_config=True)``) where it has one, else none."""
    if isinstance(cfg, DictConfig) and "hydra" in cfg:
        return list(OmegaConf.select(cfg, "hydra.overrides.task", default=None) or [])
    return []


def given_overrides_keys(overrides: Sequence[str]) -> list[tuple[str, bool]]:
    """``(key, is_group_choice)`` of each non-``hydra`` override in ``overrides``."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    keys = []
    for override in OverridesParser.create().parse_overrides(list(overrides)):
        key = override.key_or_group
        if key == "hydra" or key.startswith(("hydra.", "hydra/")):
            continue
        value = override.value()
        keys.append((key.replace("/", "."), override.is_add() is False and _is_choice(value)))
    return keys


def _is_choice(value: Any) -> bool:
    """Whether an override's value names config-group options (``tpe``, ``[push, step]``)
    rather than a value; confirmed by the composed value being a section (see
    :func:`resumed_config`)."""
    if isinstance(value, str):
        return True
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


def _given_keys(overrides: Sequence[str]) -> list[tuple[str, bool]]:
    """The command line's keys a resume compares (those of :data:`MAY_CHANGE_ON_RESUME` left
    out)."""
    return [
        (key, choice)
        for key, choice in given_overrides_keys(overrides)
        if not any(key == k or key.startswith(k + ".") for k in MAY_CHANGE_ON_RESUME)
    ]


def _select(values: Any, key: str) -> Any:
    for part in key.split("."):
        if not isinstance(values, dict) or part not in values:
            return _ABSENT
        values = values[part]
    return values


def _first_difference(key: str, old: Any, new: Any) -> tuple[str, Any, Any] | None:
    """The first leaf (dotted key, stored value, given value) where ``old`` and ``new``
    differ; None where they are equal."""
    if isinstance(old, dict) and isinstance(new, dict):
        for name in [*old, *(k for k in new if k not in old)]:
            found = _first_difference(
                f"{key}.{name}", old.get(name, _ABSENT), new.get(name, _ABSENT)
            )
            if found is not None:
                return found
        return None
    if old is _ABSENT and new is _ABSENT:
        return None
    if isinstance(old, bool) != isinstance(new, bool) or old != new:
        return key, old, new
    return None


def _shown(value: Any) -> Any:
    if value is _ABSENT:
        return "(not set)"
    if isinstance(value, dict | list):
        return json.dumps(value)
    return value


def run_search(kind: type[Campaign], spec: RunSpec, cfg: Any, run_dir: Path) -> float:
    """Run (or, with ``task.resume``, continue) a search of class ``kind`` in ``run_dir``."""
    plain = _plain(cfg)
    resume = spec.task.options.resume  # a resume's spec and cfg are its resumed_config
    if resume:
        run_dir = Path(resume)
        plain["task"]["resume"] = None  # as stored
    elif (run_dir / JOURNAL_FILE).exists():
        raise ConfigError(
            "hydra.run.dir",
            str(run_dir),
            f"already holds a campaign; continue it with task.resume={run_dir} or choose another",
        )
    _check_evaluator(spec.task.options)
    run_dir.mkdir(parents=True, exist_ok=True)
    check_writable(run_dir, OUTPUT_FILES)
    if not resume:
        (run_dir / CONFIG_FILE).write_text(yaml.safe_dump(plain, sort_keys=False))
    elif _stored_config(run_dir)["task"] != plain["task"]:  # the keys of TAKEN_ON_RESUME
        _replace(run_dir / CONFIG_FILE, yaml.safe_dump(plain, sort_keys=False))
        log.info("%s of %s updated from the command line", CONFIG_FILE, run_dir)
    campaign = kind(spec, plain, run_dir)
    handler = _log_to(run_dir / LOG_FILE)
    try:
        return campaign.run()
    finally:
        _stop_logging(handler)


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


def _check_evaluator(options: Any) -> None:
    try:
        load_evaluator(evaluator_target(options.evaluator))
    except ValueError as error:
        raise ConfigError("task.evaluator", options.evaluator, str(error)) from None


def _replace(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (a temporary file beside it, renamed over it)."""
    temporary = path.with_name(path.name + ".tmp")
    with temporary.open("w", encoding="utf-8") as file:
        file.write(text)
        file.flush()
        os.fsync(file.fileno())
    temporary.replace(path)


def _check_budget(run_dir: Path, spec: RunSpec, rows: int) -> None:
    budget = spec.task.options.rollouts
    if rows > budget and _stored_config(run_dir).get("task", {}).get("rollouts") != budget:
        raise ConfigError(
            "task.rollouts",
            budget,
            f"is below the {rows} rollouts already in {run_dir / JOURNAL_FILE}",
        )
    if rows > budget:
        raise FileError(
            run_dir / CONFIG_FILE,
            f"task.rollouts={budget} is below the {rows} rollouts already in {JOURNAL_FILE}",
        )


def _columns(spec: RunSpec) -> list[str]:
    names = spec.task.options.search_space(spec).names
    return journal_columns(names, list(spec.cost.terms), recorded_reflex_names(spec.reflexes),
                           recovery=bool(spec.perturbations))


class Campaign:
    """One campaign in one run directory: journal, optimiser, executor and the loop."""

    def __init__(self, spec: RunSpec, plain: dict[str, Any], run_dir: Path) -> None:
        self.spec = spec
        self.options: Any = spec.task.options  # a campaign's or a calibration's
        self.plain = plain
        self.run_dir = run_dir
        self.space = self.options.search_space(spec)
        journal = run_dir / JOURNAL_FILE
        if journal.exists():  # checked before the journal is opened (and its tail repaired)
            _check_budget(run_dir, spec, len(checked_rows(journal, _columns(spec))))
        self.journal = Journal(journal, _columns(spec))
        self.rejected = RejectedPoints(run_dir / REJECTED_FILE, self.space.names)
        self.mirror: StudyMirror | None = None
        real_machine = bool(spec.backend.plugin.extra.get("exclusive_realtime"))
        self.gate = OperatorGate(getattr(self.options, "gate", "none"))
        self.envelope = FallEnvelope(
            getattr(self.options, "max_fall_probability", None) if real_machine else None,
            after=getattr(self.options, "initial_random", 0),
        )
        self.safety = SafetyRecord(run_dir / SAFETY_FILE)

    def run(self) -> float:
        started = time.perf_counter()
        resumed = len(self.journal)
        executor: Executor | None = None
        with _stop_signals() as stop:
            try:
                self._open_mirror()
                # the executor first: its workers start while the optimiser is built
                if resumed < self.options.rollouts:
                    executor = self.spec.executor.create(self._evaluation())
                optimizer = self._optimizer(resumed)
                if executor is not None:
                    log.info(
                        "%s in %s: %d of %d rollouts done",
                        self.spec.task.name,
                        self.run_dir,
                        resumed,
                        self.options.rollouts,
                    )
                    self._loop(optimizer, executor)
            except KeyboardInterrupt:
                stop.shutting_down = True
                self._interrupted()
                raise SystemExit(130) from None
            finally:
                stop.shutting_down = True
                if executor is not None:
                    executor.close()
                self.journal.close()
                self.rejected.close()
                self.safety.close()
            return self._finish(optimizer, executor, resumed, time.perf_counter() - started)

    def _optimizer(self, resumed: int) -> Optimizer:
        """The optimiser, told every journal row and rejected proposal: from the study of
        ``task.storage`` if it reads one (an Optuna optimiser; the study was just made equal to
        the journal), else from the journal. Its seed depends on how many rows there are, so a
        resumed campaign draws new points instead of repeating the first run's."""
        seed = int(np.random.SeedSequence([self.spec.seed, resumed]).generate_state(1)[0])
        optimizer = self.spec.optimizer.create(self.space, seed, self.options.initial_random)
        if _multi(self.options):
            optimizer.use_objectives(len(self.options.objectives))
        if self.mirror is not None and optimizer.reads_study:
            history = self.mirror.history()
            optimizer.resume_from_study(history)
            if history:
                log.info(
                    "optimiser rebuilt from study %r in %s (%d trials)",
                    self.mirror.study.study_name, self.mirror.url, len(history),
                )
            return optimizer
        rows = self.journal.rows
        self._tell(optimizer, [{n: row[n] for n in self.space.names} for row in rows], rows)
        self._tell_rejected(optimizer, self.rejected.points())
        return optimizer

    def _tell(
        self, optimizer: Optimizer, points: list[dict[str, float]], rows: list[dict[str, Any]]
    ) -> None:
        """Tell the optimiser the journal rows of ``points``: their cost, or in a
        multi-objective campaign their objective vectors (see :mod:`morti_lab.results.pareto`)."""
        if not _multi(self.options):
            optimizer.tell(points, [row["cost"] for row in rows])
            return
        objectives, maximize = self.options.objectives, self.options.maximize
        optimizer.tell_vectors(points, [objective_vector(r, objectives, maximize) for r in rows])

    def _tell_rejected(self, optimizer: Optimizer, points: list[dict[str, float]]) -> None:
        """Tell the optimiser proposals the CPG rejected: at the failure penalty, or in a
        multi-objective campaign as failed (no vector)."""
        if not points:
            return
        if _multi(self.options):
            optimizer.tell_vectors(points, [None] * len(points))
        else:
            optimizer.tell(points, [self.spec.cost.failure_penalty] * len(points))

    def _open_mirror(self) -> None:
        """With ``task.storage``: the study that mirrors the journal, given the rows it lacks."""
        storage = getattr(self.options, "storage", None)
        if not storage:
            return
        name = getattr(self.options, "study_name", None) or self.run_dir.resolve().name
        multi = _multi(self.options)
        self.mirror = StudyMirror(
            storage,
            name,
            self.space,
            objectives=self.options.objectives if multi else None,
            maximize=self.options.maximize if multi else (),
            failure_penalty=self.spec.cost.failure_penalty,
        )
        added = self.mirror.sync(self.journal.rows, self.rejected.points())
        log.info("journal mirrored to study %r in %s (%d rows added)", name, storage, added)

    def rejection(self, point: dict[str, float]) -> str | None:
        """Why the CPG rejects ``point`` (with the run's other ``params``), or None: such a
        point is told to the optimiser at the failure penalty without a rollout."""
        try:
            build(CpgParams, {**dict(self.plain.get("params") or {}), **point}, "params")
        except ConfigError as error:
            return str(error)
        return None

    def _ask(self, optimizer: Optimizer, n: int) -> list[dict[str, float]]:
        """``n`` points the CPG accepts and, on a real machine, inside the fall envelope; each
        rejected proposal is recorded with its reason and told to the optimiser at the failure
        penalty, and it is asked again (at most :data:`MAX_REJECTED_IN_A_ROW` times in a
        row)."""
        points: list[dict[str, float]] = []
        in_a_row = 0
        while len(points) < n:
            for point in optimizer.ask(n - len(points)):
                reason = self.rejection(point) or self.envelope.rejection(
                    optimizer, point, len(self.journal)
                )
                if reason is None:
                    points.append(point)
                    in_a_row = 0
                    continue
                in_a_row += 1
                self.rejected.append(point, reason)
                if self.mirror is not None:
                    self.mirror.add_rejected_quietly(
                        point, len(self.rejected) - 1, reason, optimizer.sampler_attrs(point)
                    )
                log.info("proposal rejected before its rollout: %s", reason)
                self._tell_rejected(optimizer, [point])
            if in_a_row >= MAX_REJECTED_IN_A_ROW:
                envelope = reason.startswith(ENVELOPE_REASON)
                raise ConfigError(
                    "task.max_fall_probability" if envelope else "task.space",
                    self.envelope.limit if envelope else _shown(self.options.space),
                    f"the optimiser proposed {in_a_row} points in a row that "
                    f"{'lie outside the fall envelope' if envelope else 'the CPG rejects'} "
                    f"(the last: {reason}); "
                    f"{'raise the limit or narrow the space' if envelope else 'narrow the space'}",
                )
        return points

    def _evaluation(self) -> Evaluation:
        return Evaluation(
            evaluator=evaluator_target(self.options.evaluator),
            cfg=self.plain,
            failure_penalty=self.spec.cost.failure_penalty,
            timeout_s=self.options.rollout_timeout_s,
        )

    def _loop(self, optimizer: Optimizer, executor: Executor) -> None:
        """Keep ``workers`` rollouts running and ``queued_ahead`` proposals waiting; journal and
        tell the rollouts in the order they were proposed, one by one, each followed by the
        next proposal. A rollout that finishes before an earlier one waits for it, and its
        worker starts the waiting proposal meanwhile. So proposal k is made from the first
        k − in_flight results with the others in flight, whatever the timing: with any number
        of workers a campaign is reproducible."""
        budget = self.options.rollouts
        progress = Progress(budget, len(self.journal), label=self.spec.task.name)
        # the operator's gate confirms a rollout just before it starts: one at a time
        in_flight = 1 if self.gate.active else executor.workers + executor.queued_ahead
        finished: dict[int, Outcome] = {}
        asked = told = 0  # job keys of this invocation, in proposal order

        def top_up() -> None:
            nonlocal asked
            while asked - told < in_flight and len(self.journal) + asked - told < budget:
                for point in self._ask(optimizer, 1):
                    self.gate.before(len(self.journal) + asked - told, budget, self._last_failure())
                    executor.submit(Job(asked, point, self.spec.seed))
                    asked += 1

        top_up()
        while len(self.journal) < budget:
            outcome = executor.next_done()
            finished[outcome.job.key] = outcome
            while told in finished:
                self._record(optimizer, finished.pop(told))
                told += 1
                progress.update(len(self.journal), *self._best_and_failed(), len(self.rejected))
                top_up()

    def _record(self, optimizer: Optimizer, outcome: Outcome) -> None:
        """Journal one finished rollout, mirror it, tell the optimiser."""
        row = self.journal.append(
            outcome_row(
                outcome.result,
                outcome.job.params,
                outcome.worker,
                outcome.wall_time_s,
                outcome.started_at,
            )
        )
        self.safety.append(row["index"], outcome.result)
        if self.mirror is not None:
            self.mirror.add_quietly(row, optimizer.sampler_attrs(outcome.job.params))
        if outcome.result.failed:
            reason = outcome.result.failure_reason
            log.info("rollout %d (job %d) failed: %s", row["index"], outcome.job.key, reason)
        self._tell(optimizer, [outcome.job.params], [row])

    def _last_failure(self) -> str | None:
        """Why the journal's last rollout failed (None: it walked, or the journal is empty)."""
        rows = self.journal.rows
        if not rows or not rows[-1]["failed"]:
            return None
        return str(rows[-1]["failure_reason"] or "failed")

    def _best_and_failed(self) -> tuple[float | None, int]:
        rows = self.journal.rows
        best = min((row["cost"] for row in rows), default=None)
        return best, sum(bool(row["failed"]) for row in rows)

    def _interrupted(self) -> None:
        done = self.journal.rows_on_disk()
        message = (
            f"\ncampaign stopped: {done} of {self.options.rollouts} rollouts are in "
            f"{self.run_dir / JOURNAL_FILE}; continue with: morti-lab task.resume={self.run_dir}"
        )
        log.warning(message.strip())
        print(message, file=sys.stderr)

    def _finish(
        self, optimizer: Optimizer, executor: Executor | None, resumed: int, wall_s: float
    ) -> float:
        rows = self.journal.rows
        best = min(rows, key=lambda row: row["cost"])
        best_params = {n: best[n] for n in self.space.names}
        summary = {
            "best_cost": best["cost"],
            "best_params": best_params,
            "best_index": best["index"],
            "n_rollouts": len(rows),
            "n_failed": sum(bool(row["failed"]) for row in rows),
            "n_rejected": len(self.rejected),
            "optimizer": self.spec.optimizer.name,
            "executor": self.spec.executor.name,
            "workers": executor.workers if executor is not None else None,
            "resumed_rows": resumed,
            "wall_time_s": wall_s,
            "optimizer_overhead_s": optimizer.overhead_s,
            "optimizer_cpu_s": optimizer.overhead_cpu_s,
            "worker_idle_share": utilisation(
                rows[resumed:], executor.workers if executor is not None else None
            ).idle_share,
        }
        if self.envelope.limit is not None:
            summary["max_fall_probability"] = self.envelope.limit
            summary["fall_envelope_kept"] = not self.envelope.unmodelled
            summary["n_outside_envelope"] = self.rejected.envelope_rejections()
            summary["n_unchecked"] = self.envelope.unchecked
        loop = loop_summary(read_safety(self.run_dir / SAFETY_FILE))
        if loop is not None:
            summary["loop"] = loop
        if _multi(self.options):
            summary["objectives"] = list(self.options.objectives)
            summary["maximize"] = list(self.options.maximize)
            summary["pareto_front"] = pareto_front(
                rows, self.options.objectives, self.options.maximize, self.space.names
            )
        self._write_results(best, summary)
        return float(best["cost"])

    def _write_results(self, best: dict[str, Any], summary: dict[str, Any]) -> None:
        """campaign.json and best_params.yaml, and how to replay the best rollout."""
        best_params = summary["best_params"]
        (self.run_dir / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n")
        all_params = {**dict(self.plain["params"]), **best_params}
        (self.run_dir / BEST_PARAMS_FILE).write_text(yaml.safe_dump(all_params, sort_keys=False))
        log.info(
            "best cost %.4g at rollout %d; %s written",
            best["cost"],
            best["index"],
            BEST_PARAMS_FILE,
        )
        print(
            f"best cost {best['cost']:.4g} (rollout {best['index']}); replay it with: "
            f"morti-lab task=rollout task.params_file={self.run_dir / BEST_PARAMS_FILE}"
        )


def _multi(options: Any) -> bool:
    """Whether the search's options ask for objectives other than the cost (a calibration's
    have none)."""
    return bool(getattr(options, "multi_objective", False))


class RejectedPoints:
    """``rejected.csv``: the proposals rejected before their rollout, one row each (the search
    space's parameters and the reason: the CPG's, or the fall envelope's, which starts with
    ``safety envelope``), appended and fsynced as they come. A resume tells them to the optimiser
    again at the failure penalty; a torn last row (a kill) is left out."""

    def __init__(self, path: Path, names: Sequence[str]) -> None:
        self.path = path
        self.names = list(names)
        self._reasons: list[str] = []
        self._rows = self._read()
        self._file: Any = None

    def __len__(self) -> int:
        return len(self._rows)

    def points(self) -> list[dict[str, float]]:
        return [dict(point) for point in self._rows]

    def envelope_rejections(self) -> int:
        """How many rows the fall envelope rejected."""
        return sum(reason.startswith(ENVELOPE_REASON) for reason in self._reasons)

    def append(self, point: dict[str, float], reason: str) -> None:
        if self._file is None:
            new = not self.path.exists() or self.path.stat().st_size == 0
            self._file = self.path.open("a", encoding="utf-8", newline="")
            if new:
                csv.writer(self._file, lineterminator="\n").writerow([*self.names, "reason"])
        cells = [repr(float(point[n])) for n in self.names]
        csv.writer(self._file, lineterminator="\n").writerow([*cells, reason])
        self._file.flush()
        os.fsync(self._file.fileno())
        self._rows.append({n: float(point[n]) for n in self.names})
        self._reasons.append(reason)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def _read(self) -> list[dict[str, float]]:
        if not self.path.is_file():
            return []
        text = self.path.read_text(encoding="utf-8")
        complete = text if text.endswith("\n") else text[: text.rfind("\n") + 1]
        rows = []
        for line_number, row in enumerate(csv.DictReader(io.StringIO(complete)), start=2):
            try:
                rows.append({n: float(row[n]) for n in self.names})
                self._reasons.append(str(row.get("reason") or ""))
            except (KeyError, TypeError, ValueError):
                raise FileError(
                    self.path, f"line {line_number} is not a point of {', '.join(self.names)}"
                ) from None
        return rows


def _plain(cfg: Any) -> dict[str, Any]:
    """The composed config as plain containers, without the ``hydra`` section."""
    if isinstance(cfg, DictConfig):  # the hydra section is left unresolved
        return {str(k): to_container(cfg[k]) for k in cfg if k != "hydra"}
    return {k: v for k, v in dict(cfg).items() if k != "hydra"}


def _journal_of(task: Any) -> str:
    """The journal a resumable task keeps (its plugin's ``journal``; a campaign's rollouts.csv)."""
    try:
        return str(registry.get("task", str(task)).extra.get("journal", JOURNAL_FILE))
    except KeyError:
        return JOURNAL_FILE


def _stored_config(run_dir: Path, journal: str = JOURNAL_FILE) -> dict[str, Any]:
    """The mapping in ``run_dir``'s campaign_config.yaml; :class:`FileError` says what is wrong
    with it (missing, empty, not a mapping, not YAML: with line and column). ``journal``: the
    file that makes ``run_dir`` a run to resume."""
    stored_file = run_dir / CONFIG_FILE
    if not (run_dir / journal).is_file():
        raise ConfigError(
            "task.resume", str(run_dir), f"not a campaign run directory (no {journal})"
        )
    if not stored_file.is_file():
        hydra_config = run_dir / ".hydra" / "config.yaml"
        hint = (
            f"; {hydra_config} holds the config the campaign started with: copy it there"
            if hydra_config.is_file()
            else ""
        )
        raise FileError(stored_file, f"is missing beside {journal}{hint}")
    try:
        stored = yaml.safe_load(stored_file.read_text(encoding="utf-8"))
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        problem = getattr(error, "problem", None) or type(error).__name__
        line = mark.line + 1 if mark is not None else None
        column = str(mark.column + 1) if mark is not None else None
        raise FileError(stored_file, f"is not valid YAML: {problem}", line, column) from None
    if stored is None:
        raise FileError(stored_file, "is empty")
    if not isinstance(stored, dict):
        raise FileError(stored_file, f"is not a config mapping (it holds {stored!r:.40})")
    return upgrade_stored(stored)


_LOGGERS = ("morti_lab", RAYLET_LOGGER)
"""The loggers campaign.log records: the package's, and the raylet's (the log only)."""


def _log_to(path: Path) -> logging.Handler:
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    for name in _LOGGERS:
        logger = logging.getLogger(name)
        logger.addHandler(handler)
        if logger.getEffectiveLevel() > logging.INFO:
            logger.setLevel(logging.INFO)
    return handler


def _stop_logging(handler: logging.Handler) -> None:
    for name in _LOGGERS:
        logging.getLogger(name).removeHandler(handler)
    handler.close()


class _StopState:
    """Whether the campaign is shutting down (workers stopping, summary being written)."""

    shutting_down = False


@contextmanager
def _stop_signals() -> Iterator[_StopState]:
    """While rollouts run, SIGTERM acts like Ctrl-C (a clean stop, journal intact); once the
    campaign shuts down, SIGTERM and Ctrl-C are held off so that the shutdown completes."""
    state = _StopState()
    if threading.current_thread() is not threading.main_thread():
        yield state
        return

    def interrupt(signum: int, frame: Any) -> None:
        if state.shutting_down:
            log.warning("signal %d during shutdown: finishing the shutdown first", signum)
            return
        raise KeyboardInterrupt

    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield state
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
