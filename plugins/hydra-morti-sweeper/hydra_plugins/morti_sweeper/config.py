"""Structured config of ``hydra/sweeper=morti`` (stored in Hydra's ConfigStore on import).

The search space comes from ``params`` and from sweep overrides on the command line, in Hydra's
sweep syntax: ``interval(a, b)``, ``int(interval(a, b))``, ``tag(log, interval(a, b))``,
``choice(...)`` or ``a,b,c``, and ``range(start, stop, step)``. No ``from __future__ import
annotations`` here: Hydra's plugin scan runs this module before it is in ``sys.modules``, where
string annotations of a dataclass cannot be resolved.
"""

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore


@dataclass
class MortiSweeperConf:
    _target_: str = "hydra_plugins.morti_sweeper.morti_sweeper.MortiSweeper"

    # The morti-lab optimiser (`morti-lab task=plugins` lists them): skopt_gp, tpe, cmaes, gp,
    # random, ... It starts from the options of morti-lab's preset conf/optimizer/<name>.yaml
    # where there is one (those of `morti-lab optimizer=<name>`). nsga2: Optuna's NSGA-II.
    optimizer: str = "skopt_gp"

    # Options over the preset's, e.g. {n_points: 500} (`+hydra.sweeper.optimizer_options.x=v`).
    optimizer_options: dict[str, Any] = field(default_factory=dict)

    # Trials (jobs) in all; a resumed sweep runs only those its study is missing.
    n_trials: int = 20

    # Jobs asked for at once and launched together through the configured launcher.
    n_jobs: int = 1

    # The former name of n_jobs, still accepted (null: n_jobs decides).
    batch_size: int | None = None

    # Seeds the optimiser (a resumed sweep derives a new seed from it and the trials done).
    seed: int = 0

    # Jobs drawn at random before a model-based optimiser (GP, TPE, ...) models the value.
    initial_random: int = 5

    # minimize or maximize, or a list of them for a task returning several (nsga2, tpe, random).
    direction: Any = "minimize"

    # Optuna storage URL of the study that records every trial (null: in memory); resumable.
    storage: str | None = None

    # The study's name in the storage (null: a new generated name, so no resume).
    study_name: str | None = None

    # Share of failed jobs (an error, or a return value that is not a finite number) tolerated
    # in one batch before the sweep stops with the first job's error.
    max_failure_rate: float = 0.0

    # The search space as `key: sweep expression`, e.g. {x: "interval(-5, 5)"}; sweep
    # overrides on the command line add to it and win over it.
    params: dict[str, str] | None = None

    # Dotpath of f(cfg, trial) adding (conditional) parameters with Optuna's trial.suggest_*.
    custom_search_space: str | None = None


ConfigStore.instance().store(
    group="hydra/sweeper", name="morti", node=MortiSweeperConf, provider="hydra-morti-sweeper"
)
