"""Resume: the config a ``task.resume`` really runs (the stored campaign_config.yaml, compared
with the keys its command line sets), the checks it needs before anything is written, and the
stored config read with a message naming what is wrong with it.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml
from omegaconf import DictConfig, OmegaConf

from morti_lab import registry
from morti_lab.campaign.files import CONFIG_FILE, OUTPUT_FILES, check_writable
from morti_lab.config import ConfigError, FileError, to_container
from morti_lab.reflexes.base import recorded_reflex_names
from morti_lab.results.journal import JOURNAL_FILE, checked_rows, journal_columns
from morti_lab.run_spec import RunSpec, upgrade_stored, validate_run


def check_campaign(spec: RunSpec) -> None:
    """The checks a resume needs before anything is written (run by the command's preflight on
    the config the resume will run, :func:`resumed_config`): the journal's rows and header, the
    budget, every output file writable."""
    resume = spec.task.options.resume
    if not resume:
        return
    run_dir = Path(resume)
    rows = checked_rows(run_dir / JOURNAL_FILE, campaign_columns(spec))
    check_budget(run_dir, spec, len(rows))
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
    stored = stored_config(run_dir, _journal_of(task))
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
                shown(new_value),
                f"the campaign in {run_dir} ran with {where}={shown(old_value)} "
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
    resumed = resumed_config(plain_config(cfg), overrides)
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


def shown(value: Any) -> Any:
    if value is _ABSENT:
        return "(not set)"
    if isinstance(value, dict | list):
        return json.dumps(value)
    return value


def check_budget(run_dir: Path, spec: RunSpec, rows: int) -> None:
    """Raise unless the journal's ``rows`` fit in ``spec``'s budget: :class:`ConfigError` for a
    budget the command line set, :class:`FileError` for the stored one."""
    budget = spec.task.options.rollouts
    if rows > budget and stored_config(run_dir).get("task", {}).get("rollouts") != budget:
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


def campaign_columns(spec: RunSpec) -> list[str]:
    """The journal's columns of ``spec``'s search."""
    names = spec.task.options.search_space(spec).names
    return journal_columns(names, list(spec.cost.terms), recorded_reflex_names(spec.reflexes),
                           recovery=bool(spec.perturbations))


def plain_config(cfg: Any) -> dict[str, Any]:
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


def stored_config(run_dir: Path, journal: str = JOURNAL_FILE) -> dict[str, Any]:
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

