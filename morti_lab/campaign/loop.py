"""A search over a journal: the optimiser proposes, the executor runs rollouts with
``workers`` in flight (one more is asked as each finishes), each finished rollout goes to
rollouts.csv before the optimiser is told; ``task.resume=<run dir>`` continues a stopped search
there (:mod:`morti_lab.campaign.resume`). ``task=campaign`` (the CPG) and ``task=calibrate``
(robot keys) each run one. At the end: campaign.json and best_params.yaml. A damaged or
unwritable run directory stops the search before its first rollout with one line naming the
file. The operator's gate (``task.gate``) and, on a real machine (``backend=hardware``), the
fall envelope are :mod:`morti_lab.campaign.safety`'s.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from morti_lab.campaign.files import (
    BEST_PARAMS_FILE,
    CONFIG_FILE,
    LOG_FILE,
    OUTPUT_FILES,
    REJECTED_FILE,
    SUMMARY_FILE,
    check_writable,
    replace_file,
)
from morti_lab.campaign.logs import CampaignLog
from morti_lab.campaign.rejected import RejectedPoints
from morti_lab.campaign.resume import (
    campaign_columns,
    check_budget,
    plain_config,
    shown,
    stored_config,
)
from morti_lab.campaign.safety import (
    ENVELOPE_REASON,
    SAFETY_FILE,
    FallEnvelope,
    OperatorGate,
    SafetyRecord,
    loop_summary,
    read_safety,
)
from morti_lab.campaign.signals import stop_signals
from morti_lab.config import ConfigError, build
from morti_lab.cpg.params import CpgParams
from morti_lab.executors.base import (
    Evaluation,
    Executor,
    Job,
    Outcome,
    evaluator_of,
)
from morti_lab.optimizers.base import Optimizer
from morti_lab.results.journal import JOURNAL_FILE, Journal, checked_rows, outcome_row
from morti_lab.results.pareto import objective_vector, pareto_front
from morti_lab.results.progress import Progress
from morti_lab.results.study import StudyMirror
from morti_lab.results.utilisation import utilisation
from morti_lab.run_spec import RunSpec

log = logging.getLogger(__name__)

MAX_REJECTED_IN_A_ROW = 500
"""Proposals rejected one after another (by the CPG or the fall envelope) before the campaign
gives up on its space."""


def run_search(kind: type[Campaign], spec: RunSpec, cfg: Any, run_dir: Path) -> float:
    """Run (or, with ``task.resume``, continue) a search of class ``kind`` in ``run_dir``."""
    plain = plain_config(cfg)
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
    elif stored_config(run_dir)["task"] != plain["task"]:  # the keys of TAKEN_ON_RESUME
        replace_file(run_dir / CONFIG_FILE, yaml.safe_dump(plain, sort_keys=False))
        log.info("%s of %s updated from the command line", CONFIG_FILE, run_dir)
    campaign = kind(spec, plain, run_dir)
    with CampaignLog(run_dir / LOG_FILE) as logs:
        return campaign.run(logs)


def _check_evaluator(options: Any) -> None:
    try:
        evaluator_of(options.evaluator)
    except ValueError as error:
        raise ConfigError("task.evaluator", options.evaluator, str(error)) from None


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
            check_budget(run_dir, spec, len(checked_rows(journal, campaign_columns(spec))))
        self.journal = Journal(journal, campaign_columns(spec))
        self.rejected = RejectedPoints(run_dir / REJECTED_FILE, self.space.names)
        self.mirror: StudyMirror | None = None
        real_machine = bool(spec.backend.plugin.extra.get("exclusive_realtime"))
        self.gate = OperatorGate(getattr(self.options, "gate", "none"))
        self.envelope = FallEnvelope(
            getattr(self.options, "max_fall_probability", None) if real_machine else None,
            after=getattr(self.options, "initial_random", 0),
        )
        self.safety = SafetyRecord(run_dir / SAFETY_FILE)

    def run(self, logs: CampaignLog | None = None) -> float:
        """Run the loop until the budget is spent; ``logs``: the campaign's log, which also
        records the loggers the executor declares."""
        started = time.perf_counter()
        resumed = len(self.journal)
        executor: Executor | None = None
        with stop_signals() as stop:
            try:
                self._open_mirror()
                # the executor first: its workers start while the optimiser is built
                if resumed < self.options.rollouts:
                    executor = self.spec.executor.create(self._evaluation())
                    if logs is not None:
                        logs.follow(executor)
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
                    self.envelope.limit if envelope else shown(self.options.space),
                    f"the optimiser proposed {in_a_row} points in a row that "
                    f"{'lie outside the fall envelope' if envelope else 'the CPG rejects'} "
                    f"(the last: {reason}); "
                    f"{'raise the limit or narrow the space' if envelope else 'narrow the space'}",
                )
        return points

    def _evaluation(self) -> Evaluation:
        return Evaluation(
            evaluator=evaluator_of(self.options.evaluator),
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
