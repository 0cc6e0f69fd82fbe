"""The optimiser-driven search over a journal (a campaign, a calibration): the loop
(:mod:`~morti_lab.campaign.loop`), resume and the stored config
(:mod:`~morti_lab.campaign.resume`), the run directory's files
(:mod:`~morti_lab.campaign.files`), the rejected proposals (:mod:`~morti_lab.campaign.rejected`),
the operator's gate and the fall envelope (:mod:`~morti_lab.campaign.safety`), the signals
(:mod:`~morti_lab.campaign.signals`) and campaign.log (:mod:`~morti_lab.campaign.logs`).
"""

from morti_lab.campaign.files import (
    BEST_PARAMS_FILE,
    CONFIG_FILE,
    LOG_FILE,
    OUTPUT_FILES,
    REJECTED_FILE,
    SUMMARY_FILE,
    check_writable,
)
from morti_lab.campaign.loop import MAX_REJECTED_IN_A_ROW, Campaign, run_search
from morti_lab.campaign.rejected import RejectedPoints
from morti_lab.campaign.resume import (
    MAY_CHANGE_ON_RESUME,
    TAKEN_ON_RESUME,
    check_campaign,
    command_line_overrides,
    resolve_run,
    resumed_config,
)
from morti_lab.campaign.safety import GATES, SAFETY_FILE
from morti_lab.results.journal import JOURNAL_FILE

__all__ = [
    "BEST_PARAMS_FILE",
    "CONFIG_FILE",
    "GATES",
    "JOURNAL_FILE",
    "LOG_FILE",
    "MAX_REJECTED_IN_A_ROW",
    "MAY_CHANGE_ON_RESUME",
    "OUTPUT_FILES",
    "REJECTED_FILE",
    "SAFETY_FILE",
    "SUMMARY_FILE",
    "TAKEN_ON_RESUME",
    "Campaign",
    "RejectedPoints",
    "check_campaign",
    "check_writable",
    "command_line_overrides",
    "resolve_run",
    "resumed_config",
    "run_search",
]
