"""Composition-time checks of a command line, before Hydra creates any run directory.

The overrides are composed with Hydra's compose API (a sweep is checked through each of its
listed values) and the result validated by :func:`morti_lab.run_spec.validate_run`, then by
the task's own ``preflight`` check where it registered one (a resumed campaign's files); a
multirun's sweeper config by the sweeper class's ``check_config`` where it has one. Hydra's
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

from morti_lab.config import ConfigError, to_container
from morti_lab.registry import did_you_mean
from morti_lab.run_spec import MOVED_KEYS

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
            check_sweeper(overrides)
            warning = identical_seeds_warning(overrides, parsed)
            if warning:
                print(f"morti-lab: warning: {warning}", file=sys.stderr)


def identical_seeds_warning(overrides: list[str], parsed: list[Any]) -> str | None:
    """A warning when a rollout sweep varies ``seed`` (on the command line, in a preset's
    ``hydra.sweeper.params`` or as ``task.seeds``) while no random input is switched on."""
    from morti_lab.run_spec import random_inputs, validate_run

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
            "robot.foot.pressure_noise, robot.rig.contact_loss_rate_hz, a random perturbation): "
            "the rollouts will be identical")


def check_sweeper(overrides: list[str]) -> None:
    """Check the sweeper's own keys (``hydra.sweeper.*``) as Hydra will compose them, with the
    sweeper class's ``check_config(options, arguments)`` where it has one (``hydra/sweeper=morti``
    does): ``options`` are its keys, ``arguments`` the overrides Hydra will pass its ``sweep``.
    Call it inside an initialised Hydra (:func:`preflight` does)."""
    parser = OverridesParser.create()
    try:
        parsed = parser.parse_overrides(overrides)
    except HydraException as error:
        raise ConfigError("command line", " ".join(overrides), _first_line(error)) from None
    own = [o for o in parsed if o.key_or_group.split(".", 2)[:2] == ["hydra", "sweeper"]]
    for override in own:
        if override.is_sweep_override():
            raise _swept_sweeper_key(override)
    plain = [o.input_line for o in parsed if not o.is_sweep_override()]
    base = [line for line in plain if line not in {o.input_line for o in own}]
    node, pending = _sweeper_node(plain), []
    if node is None:  # a key of its own that Hydra refuses: apply them to the config without
        node, pending = _sweeper_node(base), own
    if node is None:  # something else Hydra refuses: Hydra says what
        return
    check = _sweeper_check(OmegaConf.select(node, "_target_", default=None))
    if check is None:
        return
    options = _values(node)
    for override in pending:
        _apply(options, override)
    check(options, [o.input_line for o in parsed if not _is_hydra(o.input_line)])
    for override in pending:  # the sweeper accepts them: say why Hydra does not
        _check_mergeable(base, override)


def _swept_sweeper_key(override: Any) -> ConfigError:
    """The error of a sweep over one of the sweeper's own keys, which Hydra does not allow."""
    key, value = override.key_or_group, _value_text(override)
    name = key.removeprefix("hydra.sweeper.params.")
    searched = f"; to search {name}, sweep it on the command line: {name}={value}"
    return ConfigError(key, value, "takes one value: Hydra's own config cannot be swept"
                       + (searched if name != key else ""))


def _check_mergeable(base: list[str], override: Any) -> None:
    """Raise :class:`ConfigError` if Hydra cannot apply ``override`` to the config of ``base``."""
    key, value = override.key_or_group, _value_text(override)
    try:
        compose(config_name="config", overrides=[*base, override.input_line],
                return_hydra_config=True)
    except (HydraException, OmegaConfBaseException) as error:
        if "To append to your config use" in str(error):
            allowed = f"not in the config: add it with +{key}={value}"
            raise ConfigError(key, value, allowed) from None
        raise ConfigError(key, value, _first_line(error.__cause__ or error)) from None
    except Exception:  # OmegaConf's bare errors: merging a mapping into a null key
        raise ConfigError(key, value, "Hydra cannot merge it into the sweeper's null key: set it "
                          "in a config file, or sweep the keys on the command line") from None


def _sweeper_node(overrides: list[str]) -> Any:
    """``hydra.sweeper`` composed with ``overrides``; None if they do not compose."""
    try:
        cfg = compose(config_name="config", overrides=overrides, return_hydra_config=True)
    except Exception:  # OmegaConf may fail with a bare error (merging a mapping into a null)
        return None
    return cfg.hydra.sweeper


def _sweeper_check(target: Any) -> Any:
    """The ``check_config`` of the sweeper class ``target``, or None."""
    from hydra.utils import get_class

    if not isinstance(target, str):
        return None
    try:
        return getattr(get_class(target), "check_config", None)
    except (ImportError, ValueError):
        return None


def _values(node: Any) -> dict[str, Any]:
    """The keys of a sweeper's node as plain values (Hydra's ``_target_`` and the like aside);
    a key whose interpolation does not resolve yet is left to the sweeper's own checks."""
    values: dict[str, Any] = {}
    for key in node:
        if str(key).startswith("_"):
            continue
        try:
            values[str(key)] = to_container(node[key])
        except OmegaConfBaseException:
            continue
    return values


def _apply(options: dict[str, Any], override: Any) -> None:
    """Apply one ``hydra.sweeper[.key...]`` override to the plain ``options``."""
    path = override.key_or_group.split(".")[2:]
    if not path:
        value = override.value()
        if isinstance(value, dict):
            options.update(value)
        return
    parent = options
    for part in path[:-1]:
        if not isinstance(parent.get(part), dict):
            parent[part] = {}
        parent = parent[part]
    if override.is_delete():
        parent.pop(path[-1], None)
        return
    value, old = override.value(), parent.get(path[-1])
    if isinstance(old, dict) and isinstance(value, dict):
        value = {**old, **value}
    parent[path[-1]] = value


def _value_text(override: Any) -> str:
    return override.input_line.split("=", 1)[1] if "=" in override.input_line else ""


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
    from morti_lab.campaign.resume import resolve_run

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
            found = _leaf_above(base, key)
            if found is not None:
                above, held = found
                return ConfigError(
                    key, value, f"{above} is {held!r}, not a section: set {above} as a whole "
                    f"(e.g. {above}='{{...}}')")
            top = key.split(".")[0]
            hint = did_you_mean(top, list(base))
            return ConfigError(key, value, f"unknown section {top!r}{hint}")
        if OmegaConf.is_dict(parent) and leaf not in parent:
            known = sorted(str(k) for k in parent)
            return ConfigError(
                key, value, f"unknown key{did_you_mean(leaf, known)}; allowed: {', '.join(known)}"
            )
    return ConfigError("command line", " ".join(overrides), _first_line(error))


def _leaf_above(base: Any, key: str) -> tuple[str, Any] | None:
    """The first key above ``key`` that holds a plain value (``robot.legs: auto`` below
    ``robot.legs.FL.hip``), with that value; None where every key above is a section or
    missing."""
    parts = key.split(".")
    for end in range(1, len(parts)):
        above = ".".join(parts[:end])
        held = OmegaConf.select(base, above)
        if held is None:
            return None
        if not OmegaConf.is_config(held):
            return above, held
    return None


def _first_line(error: Exception) -> str:
    text = str(error).strip() or type(error).__name__
    return text.splitlines()[0]
