"""Composition-time checks of a command line, before Hydra creates any run directory.

The overrides are composed with Hydra's compose API (a sweep is checked through each of its
listed values) and the result validated by :func:`morti_lab.spec.validate_run`, then by
the task's own ``preflight`` check where it registered one (a resumed campaign's files). Hydra's
own composition errors are turned into the same one-line form: key, value, what is allowed.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from morti_lab.config import ConfigError
from morti_lab.registry import did_you_mean
from morti_lab.spec import MOVED_KEYS

__all__ = ["ConfigError", "preflight", "resume_overrides"]

# Flags that stop Hydra before any job runs, or that take the next argument as their value.
_INFO_FLAGS = {
    "--help",
    "-h",
    "--hydra-help",
    "--version",
    "--info",
    "-i",
    "--shell-completion",
    "-sc",
}
_FLAGS_WITH_VALUE = {
    "--config-path",
    "-cp",
    "--config-name",
    "-cn",
    "--config-dir",
    "-cd",
    "--experimental-rerun",
}
_MAX_SWEEP_CHECKS = 64
_OUTPUT_DIRS = ("hydra.run.dir", "hydra.sweep.dir")


def preflight(config_module: str, argv: list[str]) -> None:
    """Compose and validate the run(s) ``argv`` asks for; raise :class:`ConfigError` if bad."""
    overrides, skip = _overrides(argv)
    if skip:
        return
    for key, value in _assignments(overrides).items():
        if key in MOVED_KEYS:
            raise ConfigError(key, value, f"has moved: set {MOVED_KEYS[key]} instead")
        if key in _OUTPUT_DIRS:
            _check_creatable(key, value)
    parser = OverridesParser.create()
    searchpath = [o for o in overrides if o.startswith("hydra.searchpath=")]
    try:
        parsed = parser.parse_overrides([o for o in overrides if not _is_hydra(o)])
    except HydraException as error:
        raise ConfigError("command line", " ".join(overrides), _first_line(error)) from None
    with initialize_config_module(config_module=config_module, version_base="1.3"):
        for variant in _variants(parsed):
            _check([*searchpath, *variant])
        if "-m" in argv or "--multirun" in argv:
            warning = identical_seeds_warning(overrides, parsed)
            if warning:
                print(f"morti-lab: warning: {warning}", file=sys.stderr)


def identical_seeds_warning(overrides: list[str], parsed: list[Any]) -> str | None:
    """A warning when a rollout sweep varies ``seed`` (on the command line, in a preset's
    ``hydra.sweeper.params`` or as ``task.seeds``) while no random input is switched on."""
    from morti_lab.spec import random_inputs, validate_run

    plain = [o.input_line for o in parsed if not o.is_sweep_override()]
    swept = {o.key_or_group for o in parsed if o.is_sweep_override()}
    cfg = compose(config_name="config", overrides=plain, return_hydra_config=True)
    preset = OmegaConf.select(cfg, "hydra.sweeper.params", default=None) or {}
    spec = validate_run({k: v for k, v in cfg.items() if k != "hydra"})
    if spec.task.name != "rollout" or random_inputs(spec):
        return None
    seeds = getattr(spec.task.options, "seeds", None) or ()
    if "seed" in swept or "seed" in preset:
        varied = "seed is swept"
    elif len(seeds) > 1:
        varied = "task.seeds names several seeds"
    else:
        return None
    return (f"{varied} but no random input is on (robot.initial.perturbation, "
            "robot.foot.pressure_noise, a random perturbation): the rollouts will be identical")



def resume_overrides(argv: list[str]) -> list[str]:
    """Extra overrides for a resume whose ``hydra.run.dir`` is the campaign's own directory:
    Hydra's files of the resuming command go to ``.hydra/resume-<time>/`` instead of
    overwriting the ``.hydra/config.yaml`` the campaign started with."""
    values = _assignments(_overrides(argv)[0])
    resume, run_dir = values.get("task.resume"), values.get("hydra.run.dir")
    if not resume or not run_dir or "hydra.output_subdir" in values:
        return []
    if Path(resume).resolve() != Path(run_dir).resolve():
        return []
    return [f"hydra.output_subdir=.hydra/resume-{time.strftime('%Y%m%d-%H%M%S')}"]


def _assignments(overrides: list[str]) -> dict[str, str]:
    """``key=value`` overrides as a mapping (the last one of a key wins)."""
    pairs = (o.lstrip("+").split("=", 1) for o in overrides if "=" in o and o[0] != "~")
    return {key: value for key, value in pairs}


def _check_creatable(key: str, value: str) -> None:
    """Raise :class:`ConfigError` unless the directory ``value`` (up to its first ``${``) is
    there or can be made: its nearest existing ancestor is a writable directory."""
    path = Path(value.split("${", 1)[0] or ".").absolute()
    ancestor = next(p for p in (path, *path.parents) if p.exists())
    if not ancestor.is_dir():
        raise ConfigError(key, value, f"cannot be created: {ancestor} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError(key, value, f"cannot be created: {ancestor} is not writable")


def _overrides(argv: list[str]) -> tuple[list[str], bool]:
    overrides: list[str] = []
    skip_value = False
    for arg in argv:
        if skip_value:
            skip_value = False
            continue
        if arg in _INFO_FLAGS or arg.startswith("--cfg") or arg == "-c":
            return [], True
        if arg in _FLAGS_WITH_VALUE:
            skip_value = True
            continue
        if arg.startswith("-"):
            continue
        overrides.append(arg)
    return overrides, False


def _is_hydra(override: str) -> bool:
    key = override.lstrip("+~")
    return key == "hydra" or key.startswith(("hydra.", "hydra/"))


def _variants(parsed: list[Any]) -> list[list[str]]:
    """Override lists to check: the plain ones, plus each listed value of a sweep in turn."""
    plain: list[str] = []
    sweeps: list[tuple[Any, list[str]]] = []
    for override in parsed:
        if not override.is_sweep_override():
            plain.append(override.input_line)
            continue
        if override.is_interval_sweep():  # a sweeper samples it: check both ends
            interval = override.value()
            values = [str(interval.start), str(interval.end)]
        else:
            try:
                values = list(override.sweep_string_iterator())
            except HydraException:  # glob() expands against the config groups: key only
                values = []
        sweeps.append((override, values))
    variants = [plain]
    for override, values in sweeps:
        prefix = override.get_key_element()
        for value in values[:_MAX_SWEEP_CHECKS]:
            variants.append([*plain, f"{prefix}={value}"])
    return variants


def _check(overrides: list[str]) -> None:
    from morti_lab.search import resolve_run

    try:
        cfg = compose(config_name="config", overrides=overrides)
    except (HydraException, OmegaConfBaseException) as error:
        raise _explain(overrides, error) from None
    _, spec = resolve_run(cfg, overrides)  # a resume: the stored config it will run
    check = spec.task.plugin.extra.get("preflight")  # a task's checks of files it will use
    if check is not None:
        check(spec)


def _explain(overrides: list[str], error: Exception) -> ConfigError:
    """The override that broke composition, as a :class:`ConfigError` that says why."""
    parser = OverridesParser.create()
    loader = GlobalHydra.instance().config_loader()
    for line in overrides:
        override = parser.parse_override(line)
        key = override.key_or_group
        value = override.value()
        if key in loader.list_groups("") or "/" in key and loader.get_group_options(key):
            options = loader.get_group_options(key)
            chosen = value if isinstance(value, list) else [value]
            for choice in chosen:
                if choice not in options:
                    hint = did_you_mean(str(choice), options)
                    return ConfigError(
                        key, choice, f"unknown choice{hint}; available: {', '.join(options)}"
                    )
            continue
        if override.is_add() or override.is_delete():
            continue
        parent_key, _, leaf = key.rpartition(".")
        try:
            base = compose(config_name="config", overrides=[o for o in overrides if o != line])
        except (HydraException, OmegaConfBaseException):
            continue
        parent = OmegaConf.select(base, parent_key) if parent_key else base
        if parent is None:
            top = key.split(".")[0]
            hint = did_you_mean(top, list(base))
            return ConfigError(key, value, f"unknown section {top!r}{hint}")
        if OmegaConf.is_dict(parent) and leaf not in parent:
            known = sorted(str(k) for k in parent)
            return ConfigError(
                key, value, f"unknown key{did_you_mean(leaf, known)}; allowed: {', '.join(known)}"
            )
    return ConfigError("command line", " ".join(overrides), _first_line(error))


def _first_line(error: Exception) -> str:
    text = str(error).strip() or type(error).__name__
    return text.splitlines()[0]
