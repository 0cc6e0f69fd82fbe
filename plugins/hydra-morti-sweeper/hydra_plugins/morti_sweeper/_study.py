"""The Optuna study that records every trial of a morti sweep, whatever the optimiser.

In memory without ``storage``; in a storage it makes the sweep resumable: the study keeps its
search space and directions (a resumed sweep must match them), each trial its job number, and
trials left running by a stopped sweep are failed, marked ``morti:interrupted`` and run again.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import optuna
from hydra_plugins.morti_sweeper._space import SweptKey
from optuna.trial import TrialState

log = logging.getLogger(__name__)
JOB_ATTR = "morti:job"
"""Trial user attribute: the Hydra job number (the job's output directory)."""
INTERRUPTED_ATTR = "morti:interrupted"
"""Trial user attribute: the trial was running when its sweep stopped; it is run again."""
SPACE_ATTR = "morti:search_space"
"""Study user attribute: ``{key: canonical sweep}`` of the sweep that made the study."""


@dataclass
class StudyState:
    """What a (resumed) study holds: finished trials, the next job number, trials to re-run."""

    done: list[Any] = field(default_factory=list)
    """Trials that count toward ``n_trials``: completed, or failed by their job."""
    next_job: int = 0
    retry: list[dict[str, Any]] = field(default_factory=list)
    """Parameters of the trials that were running when the sweep stopped, to propose anew."""


def space_description(swept: list[SweptKey], custom_search_space: str | None) -> dict[str, str]:
    """The search space as the study stores it: canonical sweep per key."""
    described = {s.key: s.describe() for s in swept}
    if custom_search_space:
        described["custom_search_space"] = custom_search_space
    return described


def open_study(storage: Any, study_name: str | None, directions: list[str], sampler: Any) -> Any:
    """Create the study, or load it from ``storage`` when it exists there."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.create_study(
        storage=storage,
        study_name=study_name,
        directions=directions,
        sampler=sampler,
        load_if_exists=True,
    )


def check_resumable(study: Any, directions: list[str], space: dict[str, str]) -> None:
    """Refuse a study that was made with other directions or another search space."""
    stored_space = study.user_attrs.get(SPACE_ATTR)
    if stored_space is None:
        if study.trials:
            raise ValueError(
                f"study {study.study_name!r} holds {len(study.trials)} trials that "
                "hydra/sweeper=morti did not make; choose another hydra.sweeper.study_name"
            )
        study.set_user_attr(SPACE_ATTR, space)
        return
    stored_directions = [d.name.lower() for d in study.directions]
    if stored_directions != directions:
        raise ValueError(
            f"hydra.sweeper.direction={_show(directions)} differs from study "
            f"{study.study_name!r}, made with {_show(stored_directions)}"
        )
    for key in sorted(set(stored_space) | set(space)):
        stored, given = stored_space.get(key), space.get(key)
        if stored != given:
            raise ValueError(
                f"search space differs from study {study.study_name!r}: {key} was "
                f"{stored or 'not swept'}, now {given or 'not swept'}"
            )


def _show(directions: list[str]) -> str:
    return directions[0] if len(directions) == 1 else f"[{', '.join(directions)}]"


def resume(study: Any) -> StudyState:
    """Fail the trials a stopped sweep left running (or queued) and gather what to go on from."""
    state = StudyState()
    while study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
        study.ask()
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        # A trial's attributes are set through the storage (as Optuna's RetryFailedTrialCallback
        # does): building a live Trial would make the sampler propose for it.
        study._storage.set_trial_user_attr(trial._trial_id, INTERRUPTED_ATTR, True)
        study.tell(trial.number, state=TrialState.FAIL)
        state.retry.append({**trial.system_attrs.get("fixed_params", {}), **trial.params})
    if state.retry:
        log.info("%d trials were running when the sweep stopped: proposed anew", len(state.retry))
    for trial in study.get_trials(deepcopy=False):
        if trial.state == TrialState.COMPLETE or (
            trial.state == TrialState.FAIL and not trial.user_attrs.get(INTERRUPTED_ATTR)
        ):
            state.done.append(trial)
        state.next_job = max(state.next_job, int(trial.user_attrs.get(JOB_ATTR, -1)) + 1)
    return state
