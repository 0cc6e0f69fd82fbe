"""``campaign.log``: what the package logs while a campaign runs, and what the executor in use
routes to its own loggers (:attr:`Executor.loggers`, such as the Ray executor's raylet
messages), one file in the run directory."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

PACKAGE_LOGGER = "morti_lab"
"""The logger every module's logger is below."""
FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


class CampaignLog:
    """A handler writing ``path`` on the package's logger (at INFO at least) and, once
    :meth:`follow` is given the executor, on the loggers it declares; :meth:`close` takes it off
    them all."""

    def __init__(self, path: Path) -> None:
        self.handler = logging.FileHandler(path, encoding="utf-8")
        self.handler.setFormatter(logging.Formatter(FORMAT))
        self._loggers: list[str] = []
        self._route(PACKAGE_LOGGER)

    def follow(self, executor: Any) -> None:
        """Record the loggers ``executor`` (an executor or its class) declares in its
        ``loggers``."""
        for name in getattr(executor, "loggers", ()):
            self._route(name)

    def close(self) -> None:
        for name in self._loggers:
            logging.getLogger(name).removeHandler(self.handler)
        self._loggers.clear()
        self.handler.close()

    def __enter__(self) -> CampaignLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _route(self, name: str) -> None:
        if name in self._loggers:
            return
        logger = logging.getLogger(name)
        logger.addHandler(self.handler)
        if logger.getEffectiveLevel() > logging.INFO:
            logger.setLevel(logging.INFO)
        self._loggers.append(name)
