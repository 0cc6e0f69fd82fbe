"""The class Hydra discovers for ``hydra/sweeper=morti``.

Hydra imports every module under ``hydra_plugins`` when it starts (``config.py`` stores the config
node then), so this one stays thin: the optimiser machinery (morti-lab, numpy, scikit-optimize,
Optuna) lives in ``_impl.py``, which the scan skips, and is imported when a sweep is built.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig


class MortiSweeper(Sweeper):
    """Asks a morti-lab optimiser for ``n_jobs`` points, launches them as jobs, tells it
    their return values, until ``n_trials`` jobs have run."""

    def __init__(self, **options: Any) -> None:
        from hydra_plugins.morti_sweeper._impl import MortiSweeperImpl

        self.sweeper = MortiSweeperImpl(**options)

    @staticmethod
    def check_config(options: Mapping[str, Any], arguments: Sequence[str] = ()) -> None:
        """Raise a ValueError (morti-lab's ``ConfigError``, one line) naming the first bad key of
        ``options`` (those of ``hydra.sweeper``) or of the search space that ``params`` and the
        command line's ``arguments`` make. A host app calls it before Hydra creates anything."""
        from hydra_plugins.morti_sweeper._checks import check_options, search_space_of

        search_space_of(check_options(options).params, arguments)

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        self.sweeper.setup(hydra_context=hydra_context, task_function=task_function, config=config)

    def sweep(self, arguments: list[str]) -> Any:
        return self.sweeper.sweep(arguments)
