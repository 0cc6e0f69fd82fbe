"""The ``morti-lab`` command: one Hydra app whose ``task`` config group selects what a run does.

Before Hydra starts (and creates a run directory), the command line is composed once and
validated, so a bad key, value or plugin name ends the run with one line and exit status 2.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

if TYPE_CHECKING:
    from omegaconf import DictConfig

    from morti_lab.cli_checks import ConfigError

CONFIG_MODULE = "morti_lab.conf"
# Everything else is imported where it is used: a worker process of a campaign imports this
# module again (as its parent's main module) and needs none of Hydra or the command line.


def run_task(cfg: DictConfig, run_dir: Path, overrides: list[str] | None = None) -> Any:
    """Validate ``cfg`` and run its task in ``run_dir``; the task's return value is passed on
    (a float for sweepers). Every backend the task built is closed when it ends, however it
    ends (:func:`morti_lab.rollout.released`), so one failed job does not break a multirun. A resume
    (``task.resume``) runs its stored config, checked against the command line's ``overrides``
    (default: those that composed ``cfg``)."""
    from morti_lab.campaign.resume import command_line_overrides, resolve_run
    from morti_lab.rollout import released

    if overrides is None:
        overrides = command_line_overrides(cfg)
    cfg, spec = resolve_run(cfg, overrides)
    with released():
        return spec.task.plugin.factory(spec, cfg, run_dir)


_single_run_done: list[bool] = []
"""Set by a single run (not a multirun) whose task has returned: the command may then end
without the interpreter's teardown. A multirun's launcher may hold worker processes that
only its exit handlers stop, so it ends normally."""


def _run_job(cfg: DictConfig) -> Any:
    """The Hydra job: the run directory Hydra made, and the task."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from morti_lab.cli_checks import ConfigError

    hydra_config = HydraConfig.get()
    run_dir = Path(hydra_config.runtime.output_dir)
    try:
        value = run_task(cfg, run_dir, list(hydra_config.overrides.task))
    except ConfigError as error:
        _exit_with(error)
    if hydra_config.mode == RunMode.RUN:
        _single_run_done.append(True)
    return value


def main() -> None:
    """Console-script entry point."""
    import hydra

    from morti_lab import registry
    from morti_lab.cli_checks import ConfigError, preflight, resume_overrides
    from morti_lab.config_files import keep_compositions, keep_parsed_files

    args = sys.argv[1:]
    keep_parsed_files()  # the preflight, Hydra and every job of a multirun compose anew
    keep_compositions()  # Hydra composes a run, and each job of a multirun, twice
    registry.load_plugins()  # third-party entry points may add config nodes (gait=<theirs>)
    try:
        preflight(CONFIG_MODULE, args)
    except ConfigError as error:
        _exit_with(error)
    sys.argv[1:] = [*args, *resume_overrides(args)]
    entry = hydra.main(
        version_base="1.3", config_path=f"pkg://{CONFIG_MODULE}", config_name="config"
    )(_run_job)
    entry()
    if _single_run_done:  # its files are written and closed: skip the interpreter's teardown
        from morti_lab.executors.base import exit_now

        exit_now()


def _exit_with(error: ConfigError) -> NoReturn:
    """One line on stderr and exit status 2 (the traceback with ``HYDRA_FULL_ERROR=1``)."""
    if os.environ.get("HYDRA_FULL_ERROR") == "1":
        raise error
    print(f"morti-lab: error: {error}", file=sys.stderr)
    sys.exit(2)


if __name__ == "__main__":
    main()
