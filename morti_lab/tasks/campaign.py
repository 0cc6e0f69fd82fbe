"""``task=campaign``: neuroplastic matching (III-E), the Bayesian optimisation of the CPG.

``initial_random`` random rollouts, then optimiser proposals up to ``rollouts``, run by the
executor with ``workers`` rollouts in flight (one more is asked as each finishes). Each finished
rollout goes to rollouts.csv before the optimiser is told; ``task.resume=<run dir>`` continues a
stopped campaign there. At the end: campaign.json and best_params.yaml. A damaged or unwritable
run directory stops the campaign before its first rollout with one line naming the file.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from omegaconf import DictConfig, OmegaConf

from morti_lab import registry
from morti_lab.config import ConfigError, FileError, RangeError, check_range, to_container
from morti_lab.executors.base import Evaluation, Executor, Job, load_evaluator
from morti_lab.executors.ray_executor import RAYLET_LOGGER
from morti_lab.optimizers.base import Optimizer
from morti_lab.optimizers.space import PAPER_SPACE, SearchSpace
from morti_lab.registry import did_you_mean
from morti_lab.results.journal import (
    JOURNAL_FILE,
    Journal,
    checked_rows,
    journal_columns,
    outcome_row,
)
from morti_lab.results.pareto import objective_columns, objective_vector, pareto_front
from morti_lab.results.progress import Progress
from morti_lab.tasks.spec import RunSpec, validate_run

log = logging.getLogger(__name__)

CONFIG_FILE = "campaign_config.yaml"
SUMMARY_FILE = "campaign.json"
BEST_PARAMS_FILE = "best_params.yaml"
LOG_FILE = "campaign.log"
OUTPUT_FILES = (JOURNAL_FILE, CONFIG_FILE, LOG_FILE, SUMMARY_FILE, BEST_PARAMS_FILE)
"""Every file a campaign writes in its run directory."""
DEFAULT_EVALUATOR = "morti_lab.tasks.rollout:evaluate"


@dataclass(frozen=True)
class CampaignOptions:
    space: dict[str, list[float]] = field(
        default_factory=lambda: dict(PAPER_SPACE)
    )  # name -> [low, high]
    rollouts: int = 150  # budget: rollouts in all, the initial random ones included
    initial_random: int = 15  # random rollouts before the optimiser's model is used
    evaluator: str = DEFAULT_EVALUATOR  # "module:function" run for each rollout
    rollout_timeout_s: float | None = 300.0  # wall-clock limit of one rollout (None: no limit)
    resume: str | None = None  # run directory of a campaign to continue
    entrainment_s: float = 10.0  # s, rollout entrainment from standing still, not evaluated
    evaluation_s: float = 10.0  # s, the evaluated window of each rollout
    stop_at_fall: bool = True  # end a rollout's simulation at a fall
    objectives: tuple[str, ...] = ("cost",)  # journal columns optimised (more than one: a front)
    maximize: tuple[str, ...] = ()  # objectives maximised instead of minimised

    def __post_init__(self) -> None:
        SearchSpace.from_config(self.space)
        _check_objectives(self)
        check_range(self, "rollouts", 1)
        check_range(self, "initial_random", 1, self.rollouts)
        check_range(self, "rollout_timeout_s", 0.001)
        check_range(self, "entrainment_s", 0.0, 600.0)
        check_range(self, "evaluation_s", 0.01, 600.0)
        module, _, function = self.evaluator.partition(":")
        if not module or not function:
            raise RangeError("evaluator", self.evaluator, "must be 'package.module:function'")

    def search_space(self, spec: RunSpec) -> SearchSpace:
        """What the optimiser searches: the CPG parameters of ``task.space``."""
        return SearchSpace.from_config(self.space)

    @property
    def multi_objective(self) -> bool:
        """Whether the optimiser is told objective vectors instead of the cost."""
        return tuple(self.objectives) != ("cost",) or bool(self.maximize)

    def check_run(self, run: dict[str, Any]) -> None:
        """Cross-checks with the rest of the run: the objectives are journal columns, and
        anything but the plain cost needs a multi-objective optimiser."""
        if not self.multi_objective:
            return
        terms = list((run.get("cost") or {}).get("terms") or {})
        perturbations = (run.get("perturbations") or {}).values()
        perturbed = any(isinstance(v, dict) and v.get("enabled") for v in perturbations)
        columns = journal_columns([], terms, registry.names("reflex"), recovery=perturbed)
        allowed = objective_columns(columns, list(self.space))
        for name in self.objectives:
            if name not in allowed:
                raise ConfigError(
                    "task.objectives", name,
                    f"is no journal column to optimise{did_you_mean(name, allowed)}; "
                    f"allowed: {', '.join(allowed)}",
                )
        name = str((run.get("optimizer") or {}).get("name"))
        capable = [n for n in registry.names("optimizer")
                   if registry.get("optimizer", n).extra.get("multi_objective")]
        if name not in capable:
            raise ConfigError(
                "task.objectives", list(self.objectives),
                f"optimizer={name} optimises the cost alone; for objectives other than [cost] "
                f"choose optimizer={' or optimizer='.join(capable)}",
            )


def _check_objectives(options: CampaignOptions) -> None:
    objectives = list(options.objectives)
    if not objectives:
        raise RangeError("objectives", objectives, "must name at least one journal column")
    for name in objectives:
        if objectives.count(name) > 1:
            raise RangeError("objectives", objectives, f"names {name!r} twice")
    for name in options.maximize:
        if name not in objectives:
            raise RangeError("maximize", list(options.maximize),
                             f"{name!r} is not in task.objectives {objectives}")


def check_campaign(spec: RunSpec) -> None:
    """The checks a resume needs before anything is written (run by the command's preflight):
    the stored config, the journal's rows and header, the budget, every output file writable."""
    resume = spec.task.options.resume
    if not resume:
        return
    run_dir, stored_spec, _ = _resumed(Path(resume), task=spec.task.name)
    rows = checked_rows(run_dir / JOURNAL_FILE, _columns(stored_spec))
    _check_budget(run_dir, stored_spec, len(rows))
    check_writable(run_dir, OUTPUT_FILES)


@registry.register("task", "campaign", schema=CampaignOptions, preflight=check_campaign)
def run_campaign(spec: RunSpec, cfg: Any, run_dir: Path) -> float:
    """Optimise the CPG parameters of ``task.space``; returns the best cost."""
    return run_search(Campaign, spec, cfg, run_dir)


def run_search(kind: type[Campaign], spec: RunSpec, cfg: Any, run_dir: Path) -> float:
    """Run (or, with ``task.resume``, continue) a search of class ``kind`` in ``run_dir``."""
    plain = _plain(cfg)
    resume = spec.task.options.resume
    if resume:
        run_dir, spec, plain = _resumed(Path(resume), plain, spec.task.name)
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


def _check_evaluator(options: CampaignOptions) -> None:
    try:
        load_evaluator(options.evaluator)
    except ValueError as error:
        raise ConfigError("task.evaluator", options.evaluator, str(error)) from None


def _check_budget(run_dir: Path, spec: RunSpec, rows: int) -> None:
    budget = spec.task.options.rollouts
    if rows > budget:
        raise FileError(
            run_dir / CONFIG_FILE,
            f"task.rollouts={budget} is below the {rows} rollouts already in {JOURNAL_FILE}",
        )


def _columns(spec: RunSpec) -> list[str]:
    names = spec.task.options.search_space(spec).names
    return journal_columns(
        names, list(spec.cost.terms), registry.names("reflex"), recovery=bool(spec.perturbations)
    )


class Campaign:
    """One campaign in one run directory: journal, optimiser, executor and the loop."""

    def __init__(self, spec: RunSpec, plain: dict[str, Any], run_dir: Path) -> None:
        self.spec = spec
        self.options: CampaignOptions = spec.task.options
        self.plain = plain
        self.run_dir = run_dir
        self.space = self.options.search_space(spec)
        journal = run_dir / JOURNAL_FILE
        if journal.exists():  # checked before the journal is opened (and its tail repaired)
            _check_budget(run_dir, spec, len(checked_rows(journal, _columns(spec))))
        self.journal = Journal(journal, _columns(spec))

    def run(self) -> float:
        started = time.perf_counter()
        resumed = len(self.journal)
        executor: Executor | None = None
        with _stop_signals() as stop:
            try:
                optimizer = self._optimizer(resumed)
                if resumed < self.options.rollouts:
                    log.info(
                        "%s in %s: %d of %d rollouts done",
                        self.spec.task.name,
                        self.run_dir,
                        resumed,
                        self.options.rollouts,
                    )
                    executor = self.spec.executor.create(self._evaluation())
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
            return self._finish(optimizer, executor, resumed, time.perf_counter() - started)

    def _optimizer(self, resumed: int) -> Optimizer:
        """The optimiser, told every journal row. Its seed depends on how many rows there are,
        so a resumed campaign draws new points instead of repeating the first run's."""
        seed = int(np.random.SeedSequence([self.spec.seed, resumed]).generate_state(1)[0])
        optimizer = self.spec.optimizer.create(self.space, seed, self.options.initial_random)
        if _multi(self.options):
            optimizer.use_objectives(len(self.options.objectives))
        rows = self.journal.rows
        self._tell(optimizer, [{n: row[n] for n in self.space.names} for row in rows], rows)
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

    def _evaluation(self) -> Evaluation:
        return Evaluation(
            evaluator=self.options.evaluator,
            cfg=self.plain,
            failure_penalty=self.spec.cost.failure_penalty,
            timeout_s=self.options.rollout_timeout_s,
        )

    def _loop(self, optimizer: Optimizer, executor: Executor) -> None:
        """Keep ``workers`` rollouts in flight; journal each as it finishes, then tell it."""
        budget = self.options.rollouts
        progress = Progress(budget, len(self.journal), label=self.spec.task.name)
        key = 0
        while len(self.journal) < budget:
            free = min(executor.workers, budget - len(self.journal)) - executor.pending
            if free > 0:
                for point in optimizer.ask(free):
                    executor.submit(Job(key, point, self.spec.seed))
                    key += 1
            outcome = executor.next_done()
            row = self.journal.append(
                outcome_row(outcome.result, outcome.job.params, outcome.worker, outcome.wall_time_s)
            )
            if outcome.result.failed:
                reason = outcome.result.failure_reason
                log.info("rollout %d (job %d) failed: %s", row["index"], outcome.job.key, reason)
            self._tell(optimizer, [outcome.job.params], [row])
            progress.update(len(self.journal), *self._best_and_failed())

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
            "optimizer": self.spec.optimizer.name,
            "executor": self.spec.executor.name,
            "workers": executor.workers if executor is not None else None,
            "resumed_rows": resumed,
            "wall_time_s": wall_s,
            "optimizer_overhead_s": optimizer.overhead_s,
        }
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


def _plain(cfg: Any) -> dict[str, Any]:
    """The composed config as plain containers, without the ``hydra`` section."""
    values = to_container(cfg) if isinstance(cfg, DictConfig) else dict(cfg)
    return {k: v for k, v in values.items() if k != "hydra"}


def _resumed(
    run_dir: Path, current: dict[str, Any] | None = None, task: str = "campaign"
) -> tuple[Path, RunSpec, dict[str, Any]]:
    """The stored config of the search in ``run_dir`` (a ``task`` run), with the ``executor``
    section of ``current`` where given (a campaign may continue elsewhere, e.g. on a Ray
    cluster); everything else is as stored."""
    stored_file = run_dir / CONFIG_FILE
    stored = _stored_config(run_dir)
    if current is not None:
        stored["executor"] = current["executor"]
    try:
        spec = validate_run(OmegaConf.create(stored))
    except ConfigError as error:
        problem = f"{error.key}: {error.allowed}" if error.value is None else str(error)
        raise FileError(stored_file, problem) from None
    if spec.task.name != task:
        raise ConfigError(
            "task.resume", str(run_dir), f"holds a task={spec.task.name} run, not task={task}"
        )
    return run_dir, spec, stored


def _stored_config(run_dir: Path) -> dict[str, Any]:
    """The mapping in ``run_dir``'s campaign_config.yaml; :class:`FileError` says what is wrong
    with it (missing, empty, not a mapping, not YAML: with line and column)."""
    stored_file = run_dir / CONFIG_FILE
    if not (run_dir / JOURNAL_FILE).is_file():
        raise ConfigError(
            "task.resume", str(run_dir), f"not a campaign run directory (no {JOURNAL_FILE})"
        )
    if not stored_file.is_file():
        hydra_config = run_dir / ".hydra" / "config.yaml"
        hint = (
            f"; {hydra_config} holds the config the campaign started with: copy it there"
            if hydra_config.is_file()
            else ""
        )
        raise FileError(stored_file, f"is missing beside {JOURNAL_FILE}{hint}")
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
    return stored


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
