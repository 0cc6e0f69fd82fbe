"""Parsed config files and composed configs kept for the process: Hydra reads and parses every
YAML file of the config tree again at each composition, and one command composes the same
command line more than once (the preflight; Hydra itself twice for a run, to read its mode and
to run it; each job of a multirun twice, to check the batch and to launch it).

After :func:`keep_parsed_files`, each file of a ``pkg://`` config source is parsed once per
content and handed out as a copy; after :func:`keep_compositions`, Hydra composes each command
line once per run (a composition is kept while the files it read are unchanged on disk) and hands
out copies. Either way a composition gives the same config as without them.
"""

from __future__ import annotations

import copy
import os
from typing import Any

_PARSED: dict[tuple[str, str, str, int, int], Any] = {}
"""(source, provider, file, mtime in ns, size) -> the ConfigResult Hydra's config source read."""
_READ: list[tuple[str, str, str, int, int]] | None = None
"""While a composition is kept: the keys of :data:`_PARSED` it read, in order."""
KEPT_SOURCES = ("pkg", "structured")
"""The config sources whose configs a kept composition may hold: a ``pkg://`` file's state is
known (:func:`keep_parsed_files`), a ConfigStore node lives in the process; a composition that
read another (a ``file://`` search path) is composed anew each time."""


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
        if _READ is not None:
            _READ.append(key)
        result = copy.copy(parsed)
        result.config = copy.deepcopy(parsed.config)
        result.header = dict(parsed.header)
        return result

    read_once.keeps_parsed_files = True  # type: ignore[attr-defined]
    read_once.__wrapped__ = read  # type: ignore[attr-defined]  # Hydra's own reader
    source_class._read_config = read_once  # type: ignore[method-assign]


def keep_compositions() -> None:
    """Make Hydra compose each command line once per run (one config loader: a run, or a
    multirun and its jobs) and hand out copies; needs :func:`keep_parsed_files`. A command line
    with a sweep (``x=1,2``) composes as Hydra does, so does a composition that read a source
    other than :data:`KEPT_SOURCES`; a kept one is composed anew once a file it read changed.
    Hydra's composition for its mode (multirun mode: a missing default is skipped) is the
    run's where that one composes, and the run's is that one with the mode Hydra adds to its
    command line (``hydra.mode=RUN``). Calling it again changes nothing."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.types import RunMode

    load = ConfigLoaderImpl.load_configuration
    if getattr(load, "keeps_compositions", False):
        return
    parser = OverridesParser.create()

    def load_once(loader: Any, config_name: str | None, overrides: list[str],
                  run_mode: RunMode, from_shell: bool = True,
                  validate_sweep_overrides: bool = True) -> Any:
        global _READ
        plain = (loader, config_name, overrides, run_mode, from_shell, validate_sweep_overrides)
        try:
            swept = any(o.is_sweep_override() for o in parser.parse_overrides(overrides))
        except Exception:  # Hydra's own composition says what is wrong
            swept = True
        if swept:
            return load(*plain)
        kept = loader.__dict__.setdefault("_kept_compositions", {})
        mode = overrides[-1:] if overrides and overrides[-1].startswith("hydra.mode=") else []
        key = (config_name, tuple(overrides[:len(overrides) - len(mode)]), os.getcwd())
        if key in kept and _unchanged(kept[key][1]):
            cfg = copy.deepcopy(kept[key][0])
            if mode:  # the mode Hydra adds to the command line last, applied as Hydra does
                ConfigLoaderImpl._apply_overrides_to_config(parser.parse_overrides(mode), cfg)
                cfg.hydra.overrides.hydra.append(mode[0])
            return cfg
        if mode:
            return load(*plain)
        _READ = []
        try:
            cfg = load(loader, config_name, overrides, RunMode.RUN, from_shell,
                       validate_sweep_overrides)
        except Exception:
            if run_mode == RunMode.RUN:
                raise
            return load(*plain)  # what multirun mode allows: a missing default skipped
        finally:
            read, _READ = _READ, None
        if all(source.schema in KEPT_SOURCES for source in cfg.hydra.runtime.config_sources):
            kept[key] = (copy.deepcopy(cfg), read)
        return cfg

    load_once.keeps_compositions = True  # type: ignore[attr-defined]
    load_once.__wrapped__ = load  # type: ignore[attr-defined]  # Hydra's own
    ConfigLoaderImpl.load_configuration = load_once  # type: ignore[method-assign]


def _unchanged(read: list[tuple[str, str, str, int, int]]) -> bool:
    """Whether every file of ``read`` (keys of :data:`_PARSED`) has its modification time and
    size still."""
    for _, _, path, mtime_ns, size in read:
        try:
            stat = os.stat(path)
        except OSError:
            return False
        if (stat.st_mtime_ns, stat.st_size) != (mtime_ns, size):
            return False
    return True
