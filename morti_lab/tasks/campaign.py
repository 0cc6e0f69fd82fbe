"""``task=campaign``: neuroplastic matching (III-E), the Bayesian optimisation of the CPG.

``initial_random`` random rollouts, then optimiser proposals up to ``rollouts``, run by the
executor with ``workers`` rollouts in flight (one more is asked as each finishes). Each finished
rollout goes to rollouts.csv before the optimiser is told; ``task.resume=<run dir>`` continues a
stopped campaign there. At the end: campaign.json and best_params.yaml.
"""

from __future__ import annotations

import json
import logging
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
from morti_lab.config import ConfigError, RangeError, check_range, to_container
from morti_lab.executors.base import Evaluation, Executor, Job, load_evaluator
from morti_lab.optimizers.base import Optimizer
from morti_lab.optimizers.space import PAPER_SPACE, SearchSpace
from morti_lab.results.journal import JOURNAL_FILE, Journal, journal_columns, outcome_row
from morti_lab.results.progress import Progress
from morti_lab.tasks.spec import RunSpec, validate_run

log = logging.getLogger(__name__)

CONFIG_FILE = "campaign_config.yaml"
SUMMARY_FILE = "campaign.json"
BEST_PARAMS_FILE = "best_params.yaml"
LOG_FILE = "campaign.log"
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

    def __post_init__(self) -> None:
        SearchSpace.from_config(self.space)
        check_range(self, "rollouts", 1)
        check_range(self, "initial_random", 1, self.rollouts)
        check_range(self, "rollout_timeout_s", 0.001)
        check_range(self, "entrainment_s", 0.0, 600.0)
        check_range(self, "evaluation_s", 0.01, 600.0)
        module, _, function = self.evaluator.partition(":")
        if not module or not function:
            raise RangeError("evaluator", self.evaluator, "must be 'package.module:function'")


@registry.register("task", "campaign", schema=CampaignOptions)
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
    run_dir.mkdir(parents=True, exist_ok=True)
    handler = _log_to(run_dir / LOG_FILE)
    try:
        if not resume:
            (run_dir / CONFIG_FILE).write_text(yaml.safe_dump(plain, sort_keys=False))
        return kind(spec, plain, run_dir).run()
    finally:
        logging.getLogger("morti_lab").removeHandler(handler)
        handler.close()


class Campaign:
    """One campaign in one run directory: journal, optimiser, executor and the loop."""

    def __init__(self, spec: RunSpec, plain: dict[str, Any], run_dir: Path) -> None:
        self.spec = spec
        self.options: CampaignOptions = spec.task.options
        self.plain = plain
        self.run_dir = run_dir
        self.space = self._space()
        try:
            load_evaluator(self.options.evaluator)
        except ValueError as error:
            raise ConfigError("task.evaluator", self.options.evaluator, str(error)) from None
        columns = journal_columns(self.space.names, list(spec.cost.terms), registry.names("reflex"))
        self.journal = Journal(run_dir / JOURNAL_FILE, columns)

    def _space(self) -> SearchSpace:
        """What the optimiser searches: the CPG parameters of ``task.space``."""
        return SearchSpace.from_config(self.options.space)

    def run(self) -> float:
        started = time.perf_counter()
        resumed = len(self.journal)
        executor: Executor | None = None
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
                with _stop_on_sigterm():
                    self._loop(optimizer, executor)
        except KeyboardInterrupt:
            self._interrupted()
            raise SystemExit(130) from None
        finally:
            if executor is not None:
                executor.close()
            self.journal.close()
        return self._finish(optimizer, executor, resumed, time.perf_counter() - started)

    def _optimizer(self, resumed: int) -> Optimizer:
        """The optimiser, told every journal row. Its seed depends on how many rows there are,
        so a resumed campaign draws new points instead of repeating the first run's."""
        seed = int(np.random.SeedSequence([self.spec.seed, resumed]).generate_state(1)[0])
        optimizer = self.spec.optimizer.create(self.space, seed, self.options.initial_random)
        rows = self.journal.rows
        optimizer.tell(
            [{n: row[n] for n in self.space.names} for row in rows], [row["cost"] for row in rows]
        )
        return optimizer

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
            optimizer.tell([outcome.job.params], [outcome.result.cost])
            progress.update(len(self.journal), *self._best_and_failed())

    def _best_and_failed(self) -> tuple[float | None, int]:
        rows = self.journal.rows
        best = min((row["cost"] for row in rows), default=None)
        return best, sum(bool(row["failed"]) for row in rows)

    def _interrupted(self) -> None:
        done = len(self.journal)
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


def _plain(cfg: Any) -> dict[str, Any]:
    """The composed config as plain containers, without the ``hydra`` section."""
    values = to_container(cfg) if isinstance(cfg, DictConfig) else dict(cfg)
    return {k: v for k, v in values.items() if k != "hydra"}


def _resumed(run_dir: Path, current: dict[str, Any], task: str = "campaign"
             ) -> tuple[Path, RunSpec, dict[str, Any]]:
    """The stored config of the campaign in ``run_dir``, with the current ``executor`` section
    (a campaign may continue elsewhere, e.g. on a Ray cluster); everything else is as stored."""
    stored_file = run_dir / CONFIG_FILE
    if not stored_file.is_file() or not (run_dir / JOURNAL_FILE).is_file():
        raise ConfigError(
            "task.resume",
            str(run_dir),
            f"not a campaign run directory (no {CONFIG_FILE} and {JOURNAL_FILE})",
        )
    stored = yaml.safe_load(stored_file.read_text())
    stored["executor"] = current["executor"]
    spec = validate_run(OmegaConf.create(stored))
    if spec.task.name != task:
        raise ConfigError(
            "task.resume", str(run_dir), f"holds a task={spec.task.name} run, not task={task}"
        )
    return run_dir, spec, stored


def _log_to(path: Path) -> logging.Handler:
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    logger = logging.getLogger("morti_lab")
    logger.addHandler(handler)
    if logger.getEffectiveLevel() > logging.INFO:
        logger.setLevel(logging.INFO)
    return handler


@contextmanager
def _stop_on_sigterm() -> Iterator[None]:
    """Treat SIGTERM like Ctrl-C while the loop runs (clean stop, journal intact)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
