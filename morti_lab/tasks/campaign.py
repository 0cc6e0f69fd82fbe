"""``task=campaign``: neuroplastic matching (III-E), the Bayesian optimisation of the CPG.

``initial_random`` random rollouts, then optimiser proposals up to ``rollouts``, run by the
executor with ``workers`` rollouts in flight; each rollout is ``rollout.*`` long. The search
itself (journal, resume, results) is :mod:`morti_lab.campaign`; on a real machine
(``backend=hardware``) ``gate`` and ``max_fall_probability`` apply
(:mod:`morti_lab.campaign.safety`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from morti_lab import registry
from morti_lab.campaign import Campaign, check_campaign, run_search
from morti_lab.campaign.safety import GATES
from morti_lab.config import (
    ConfigError,
    RangeError,
    check_choice,
    check_range,
    defaults_from,
)
from morti_lab.executors.base import check_evaluator
from morti_lab.optimizers.space import SearchSpace
from morti_lab.reflexes.base import recorded_reflex_names
from morti_lab.registry import did_you_mean
from morti_lab.results.journal import journal_columns
from morti_lab.results.pareto import objective_columns
from morti_lab.results.study import check_storage
from morti_lab.run_spec import RunSpec


@dataclass(frozen=True)
@defaults_from("task/campaign.yaml")
class CampaignOptions:
    space: dict[str, list[float]]  # name -> [low, high]
    rollouts: int  # budget: rollouts in all, the initial random ones included
    initial_random: int  # random rollouts before the optimiser's model is used
    evaluator: str  # the registered evaluator run for each rollout
    rollout_timeout_s: float | None  # wall-clock limit of one rollout (None: no limit)
    resume: str | None  # run directory of a campaign to continue
    objectives: tuple[str, ...]  # journal columns optimised (more than one: a front)
    maximize: tuple[str, ...]  # objectives maximised instead of minimised
    storage: str | None  # Optuna storage mirroring the journal: sqlite:///<file>, a path
    study_name: str | None  # the study in task.storage (None: the run directory's name)
    gate: str  # the operator confirms each rollout, those after a failed one, or none
    max_fall_probability: float | None  # a real machine: no proposal more likely to fall runs

    def __post_init__(self) -> None:
        SearchSpace.from_config(self.space)
        check_choice(self, "gate", GATES)
        check_range(self, "max_fall_probability", 0.0, 1.0)
        _check_objectives(self)
        check_storage(self.storage)
        check_range(self, "rollouts", 1)
        check_range(self, "initial_random", 1, self.rollouts)
        check_range(self, "rollout_timeout_s", 0.001)
        check_evaluator(self.evaluator)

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
        enabled = [name for name, options in (run.get("reflexes") or {}).items()
                   if isinstance(options, dict) and options.get("enabled")]
        columns = journal_columns([], terms, recorded_reflex_names(enabled), recovery=perturbed)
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


@registry.register("task", "campaign", schema=CampaignOptions, preflight=check_campaign)
def run_campaign(spec: RunSpec, cfg: Any, run_dir: Path) -> float:
    """Optimise the CPG parameters of ``task.space``; returns the best cost."""
    return run_search(Campaign, spec, cfg, run_dir)


