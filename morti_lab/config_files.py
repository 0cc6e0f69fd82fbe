"""Parsed config files kept for the process: Hydra reads and parses every YAML file of the
config tree again at each composition, and one command composes many times (the preflight,
Hydra's own run, each job of a multirun and Hydra's check of the whole batch). After
:func:`keep_parsed_files`, each file of a ``pkg://`` config source is parsed once per content
and handed out as a copy, so a composition gives the same config as without it.
"""

from __future__ import annotations

import copy
import os
from typing import Any

_PARSED: dict[tuple[str, str, str, int, int], Any] = {}
"""(source, provider, file, mtime in ns, size) -> the ConfigResult Hydra's config source read."""


def keep_parsed_files() -> None:
    """Make Hydra's ``pkg://`` config source (morti-lab's ``conf/`` and a plugin's packaged
    configs) parse each file once per process; a file whose modification time or size
    changed is read again. Calling it again changes nothing."""
    from hydra._internal.sources_registry import SourcesRegistry
    from hydra.core.plugins import Plugins

    Plugins.instance()  # Hydra's plugin scan imports its config sources anew: wrap what it uses
    source_class = SourcesRegistry.instance().resolve("pkg")
    read = source_class._read_config
    if getattr(read, "keeps_parsed_files", False):
        return

    def read_once(source: Any, resource: Any) -> Any:
        try:
            stat = os.stat(str(resource))
        except OSError:  # not a plain file (a zip archive's member): read it as Hydra does
            return read(source, resource)
        key = (source.path, source.provider, str(resource), stat.st_mtime_ns, stat.st_size)
        parsed = _PARSED.get(key)
        if parsed is None:
            parsed = _PARSED[key] = read(source, resource)
        result = copy.copy(parsed)
        result.config = copy.deepcopy(parsed.config)
        result.header = dict(parsed.header)
        return result

    read_once.keeps_parsed_files = True  # type: ignore[attr-defined]
    read_once.__wrapped__ = read  # type: ignore[attr-defined]  # Hydra's own reader
    source_class._read_config = read_once  # type: ignore[method-assign]
